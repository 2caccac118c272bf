"""Cost and quality of the MILP labels of the CR-S dataset, per family and MILP setting.

For ``--count`` generated conflicts per family (seed ``--seed``, both radii ``--rho``,
the dataset's training radius by default) and each setting:

* ``l1-lean``: objective INPUT_L1, lean HiGHS search (the dataset default);
* ``l1-default``: INPUT_L1 with HiGHS's default search (same model, same gap);
* ``feasibility``: objective L = 0 (what the paper's Theorem 2 needs, labels arbitrary);

it reports the MILP time per pair (median, mean, p90, max), status counts, and the label
quality: the fraction of pairs whose labels, given to Algorithm 1 (two sequential
CA-MPCs), separate the pair exactly; the mean L1 input deviation of the MILP's own
solution; and the agreement of the labels with ``l1-default``'s, over all steps and over
binding steps (they may differ only where the MILP has tied optima).

The dataset build itself reports the end-to-end rate (``./l2f dataset`` prints pairs/s and
writes it to ``OUT/build-*.json``); this benchmark isolates the solver.

Usage::

    python benchmarks/bench_milp_label.py [--families paper,hard_inline,hard_offcentre]
        [--count 40] [--seed 999] [--rho 0.055] [--time-limit 3]
        [--out runs/bench/milp_label.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

_SRC = Path(__file__).resolve().parents[1] / "ros2_ws" / "src"
if str(_SRC / "l2f_deconflict") not in sys.path:
    sys.path.insert(0, str(_SRC / "l2f_deconflict"))

from l2f_core.model import DoubleIntegrator  # noqa: E402
from l2f_deconflict.case import ConflictCase  # noqa: E402
from l2f_deconflict.l2f import CampcPair, final_check, run_algorithm1  # noqa: E402
from l2f_deconflict.milp import MilpConfig, MilpObjective, prune, solve_milp  # noqa: E402
from l2f_deconflict.scenarios import generate  # noqa: E402


def settings(time_limit: float) -> dict[str, MilpConfig]:
    """The compared MILP settings (module docstring)."""
    return {
        "l1-default": MilpConfig(time_limit=time_limit, lean_search=False),
        "l1-lean": MilpConfig(time_limit=time_limit),
        "feasibility": MilpConfig(objective=MilpObjective.FEASIBILITY, time_limit=time_limit),
    }


def main(argv=None) -> int:
    """Run the benchmark; writes JSON to ``--out`` and prints a table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--families", default="paper,hard_inline,hard_offcentre")
    p.add_argument("--count", type=int, default=40)
    p.add_argument("--seed", type=int, default=999)
    p.add_argument("--rho", type=float, default=0.055)
    p.add_argument("--time-limit", type=float, default=3.0)
    p.add_argument("--out", default="runs/bench/milp_label.json")
    args = p.parse_args(argv)
    model = DoubleIntegrator()
    solvers = CampcPair(model)
    cfgs = settings(args.time_limit)
    out = {
        "benchmark": "milp_label",
        "argv": sys.argv[1:] if argv is None else list(argv),
        "platform": platform.platform(),
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "families": {},
    }
    head = (f"{'family':<15}{'setting':<13}{'median s':>9}{'mean s':>8}{'p90 s':>7}"
            f"{'max s':>7}{'A1 sep':>8}{'L1':>10}{'agree':>7}{'agree_b':>8}")  # fmt: skip
    print(head)
    for fam in args.families.split(","):
        s = generate(fam, args.count, args.seed)
        cases = [ConflictCase(s.x1[i], s.x2[i], args.rho, args.rho, s.delta, s.dt)
                 for i in range(s.n_cases)]  # fmt: skip
        binding = np.stack([~prune(c, model).guaranteed for c in cases])
        labels, rows = {}, {}
        for name, cfg in cfgs.items():
            times, status, d, sep, l1 = [], Counter(), [], 0, []
            for c in cases:
                r = solve_milp(c, model, config=cfg)
                times.append(r.solve_time_s)
                status[r.status.value] += 1
                d.append(r.decisions)
                if r.feasible:
                    out_a1 = run_algorithm1(c, r.decisions, solvers)
                    sep += bool(final_check(c, model, out_a1.u1, out_a1.u2)[0].separated)
                    l1.append(
                        float(
                            np.abs(r.inputs1 - model.plan_inputs(c.x1)).sum()
                            + np.abs(r.inputs2 - model.plan_inputs(c.x2)).sum()
                        )
                    )
            labels[name] = np.stack(d)
            t = np.asarray(times)
            rows[name] = {
                "median_s": float(np.median(t)),
                "mean_s": float(t.mean()),
                "p90_s": float(np.quantile(t, 0.9)),
                "max_s": float(t.max()),
                "status_counts": dict(status),
                "algorithm1_separation_rate": sep / len(cases),
                "mean_input_l1": float(np.mean(l1)) if l1 else float("nan"),
            }
        ref = labels["l1-default"]
        for name, row in rows.items():
            eq = labels[name] == ref
            row["label_agreement"] = float(eq.mean())
            row["label_agreement_binding"] = float(eq[binding].mean())
            print(
                f"{fam:<15}{name:<13}{row['median_s']:9.3f}{row['mean_s']:8.3f}"
                f"{row['p90_s']:7.3f}{row['max_s']:7.3f}{row['algorithm1_separation_rate']:8.3f} "
                f"{row['mean_input_l1']:10.3f}{row['label_agreement']:7.3f}"
                f"{row['label_agreement_binding']:8.3f}"
            )
        out["families"][fam] = {"count": len(cases), "settings": rows}
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
