"""The paper's Table 1: separation rate at rho/delta = 0.5, 0.95, 1.15 and time per conflict.

For each scenario family in ``--families`` (default ``paper``), ``--count`` conflicts
(>= 2000 for the reported figures) are generated with ``--seed``; every policy in
``--policies`` runs on every case at every rho/delta of ``--ratios`` through
:func:`l2f_deconflict.evaluate.sweep` (the same code as ``./l2f eval --sweep``), which also
checks every result with the independent verifier. The MILP pipelines (``milp``,
``milp-central``) are run on the first ``--milp-count`` cases only (their time is ~0.1-1 s
per case on this machine).

Reported per (family, policy): separation rate at each ratio (the paper's value beside),
and the per-case time of conflict resolution + CA-MPC pooled over the ratios: mean, std,
p50, p99 [ms] (the paper's mean and std beside: random 2.02 ms, greedy 3.82 ms, L2F
9.36 ms, MILP 68.5 s). Verifier disagreements are counted and must be 0.

Usage::

    python benchmarks/bench_l2f_table.py [--families paper,hard_inline] [--count 2000]
        [--seed 0] [--policies random,greedy,greedy-plus,milp] [--milp-count 100]
        [--ratios 0.5,0.95,1.15] [--u-max 5.9] [--v-max 2.0] [--model PATH]
        [--out runs/bench/bench_l2f_table.json] [--table-dir runs/bench/l2f_table]

Table 1 with the learned rows (the paper's L2F is the ``lstm`` pipeline)::

    python benchmarks/bench_l2f_table.py --families paper --count 5000 --seed 20261213 \
        --policies random,greedy,lstm,lstm-plus,milp --milp-count 300

``--dataset DIR`` adds the test split of a dataset folder (``./l2f dataset``: pairs
labelled by the MILP, never trained on) as one more table, named ``dataset-<folder>``.

``--model PATH`` picks the network of the ``lstm*`` pipelines (default: the shipped
model); the JSON records which file was used.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

_SRC = Path(__file__).resolve().parents[1] / "ros2_ws" / "src"
for _pkg in ("l2f_core", "l2f_planner", "l2f_deconflict"):
    if str(_SRC / _pkg) not in sys.path:
        sys.path.insert(0, str(_SRC / _pkg))

from l2f_deconflict.dataset import load_split  # noqa: E402
from l2f_deconflict.evaluate import sweep  # noqa: E402
from l2f_deconflict.registry import LEARNED_PIPELINES, pipeline_names  # noqa: E402
from l2f_deconflict.report import PAPER_ROW_OF, PAPER_TABLE1  # noqa: E402
from l2f_deconflict.scenario_io import ScenarioSet, save_scenarios  # noqa: E402
from l2f_deconflict.scenarios import FAMILIES, generate  # noqa: E402

MILP_PIPELINES = ("milp", "milp-central")


def _csv(text: str) -> list[str]:
    return [t for t in (s.strip() for s in text.split(",")) if t]


def parse_args(argv=None) -> argparse.Namespace:
    """Command-line options (module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--families", type=_csv, default=["paper"], help="'' for none")
    p.add_argument("--count", type=int, default=2000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--policies", type=_csv, default=["random", "greedy", "greedy-plus", "milp"])
    p.add_argument("--milp-count", type=int, default=100)
    p.add_argument(
        "--ratios", type=lambda s: [float(v) for v in _csv(s)], default=[0.5, 0.95, 1.15]
    )
    p.add_argument("--u-max", type=float, default=5.9)
    p.add_argument("--v-max", type=float, default=2.0)
    p.add_argument("--out", default="runs/bench/bench_l2f_table.json")
    p.add_argument("--table-dir", default="runs/bench/l2f_table")
    p.add_argument("--model", default=None, help="model file of the lstm pipelines")
    p.add_argument(
        "--dataset",
        default=None,
        help="also (or, with --families '', only) the first --count pairs of this dataset "
        "folder's test split (./l2f dataset --out): MILP-labelled pairs never trained on",
    )
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    if args.model is not None:
        if not Path(args.model).is_file():
            p.error(f"--model {args.model}: no such file")
        args.model = Path(args.model).resolve()
    unknown = [f for f in args.families if f not in FAMILIES]
    if unknown:
        p.error(f"unknown families {unknown}; known: {sorted(FAMILIES)}")
    unknown = [q for q in args.policies if q not in pipeline_names()]
    if unknown:
        p.error(f"unknown policies {unknown}; known: {list(pipeline_names())}")
    return args


def _dataset_cases(root: str, count: int) -> ScenarioSet:
    """The first ``count`` pairs of a dataset folder's test split, as a ScenarioSet."""
    data = load_split(root, "test")
    data = data.subset(slice(0, min(count, data.n_samples)))
    return ScenarioSet(
        dt=data.dt, delta=data.delta, x1=data.x1, x2=data.x2, rho1=data.rho1,
        rho2=data.rho2, extras={"family": data.family},
    )  # fmt: skip


def _print_table(family: str, rows: list[dict], ratios: list[float]) -> None:
    cols = "".join(f"{'rho/d=' + format(r, 'g'):>18}" for r in ratios)
    head = f"{'policy':<14}{cols}{'mean ms':>20}{'std ms':>10}{'p50 ms':>9}{'p99 ms':>9}"
    print(f"\n== {family} ==  (paper's value in parentheses)")
    print(head)
    print("-" * len(head))
    for row in rows:
        paper = PAPER_TABLE1.get(PAPER_ROW_OF.get(row["policy"], ""), None)
        cells = ""
        for r in ratios:
            key = f"{r:g}"
            v = row["separation_rate"][key]
            pv = row["paper_separation_rate"][key]
            txt = "n/a" if v is None else f"{v:.3f}"
            txt += f" ({pv:.3f})" if pv is not None else ""
            cells += f"{txt:>18}"
        pm = f" ({1e3 * paper.time_mean_s:g})" if paper else ""
        print(
            f"{row['policy']:<14}{cells}{row['time_mean_ms']:>10.2f}{pm:>10}"
            f"{row['time_std_ms']:>10.2f}{row['time_p50_ms']:>9.2f}{row['time_p99_ms']:>9.2f}"
        )


def main(argv=None) -> int:
    """Run the benchmark; returns 0, or 1 when the verifier disagreed somewhere."""
    args = parse_args(argv)
    out = Path(args.out)
    payload = {
        "benchmark": "bench_l2f_table",
        "argv": sys.argv[1:] if argv is None else list(argv),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "paper_table1": {
            k: {
                "rates": dict((f"{r:g}", v) for r, v in p.rates),
                "time_mean_s": p.time_mean_s,
                "time_std_s": p.time_std_s,
            }
            for k, p in PAPER_TABLE1.items()
        },
        "families": {},
    }
    if any(q in LEARNED_PIPELINES for q in args.policies):
        from l2f_deconflict.lstm_policy import resolve_model_path

        path = resolve_model_path(args.model)
        payload["lstm_model"] = {
            "path": str(path),
            "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
        }
    n_dis = 0
    sources = [(f, None) for f in args.families]
    if args.dataset:
        sources.append((f"dataset-{Path(args.dataset).name}", args.dataset))
    for family, dataset in sources:
        t0 = time.perf_counter()
        sset = (
            generate(family, args.count, args.seed)
            if dataset is None
            else _dataset_cases(dataset, args.count)
        )
        gen_s = time.perf_counter() - t0
        table_dir = Path(args.table_dir) / family
        save_scenarios(table_dir / "scenarios.npz", sset)
        limits = {q: min(args.milp_count, args.count) for q in MILP_PIPELINES}
        t0 = time.perf_counter()
        res = sweep(
            sset, args.policies, table_dir, ratios=args.ratios, limits=limits,
            seed=args.seed, u_max=args.u_max, v_max=args.v_max,
            progress=not args.no_progress, save_result_files=True, model_path=args.model,
            meta={"family": family, "seed": args.seed, "count": sset.n_cases,
                  "milp_count": limits["milp"], "dataset": dataset},
        )  # fmt: skip
        wall = time.perf_counter() - t0
        table = json.loads(Path(res.files["table_json"]).read_text())
        _print_table(family, table["rows"], args.ratios)
        acceptance = sset.extras.get("acceptance_rate")
        acceptance = None if acceptance is None else float(acceptance)
        origin = (
            f"generated in {gen_s:.2f} s, acceptance {acceptance:.1%}"
            if dataset is None
            else f"test split of {dataset}"
        )
        print(
            f"({sset.n_cases} cases, {origin}; sweep {wall:.0f} s; verifier "
            f"disagreements {res.n_disagreements}; table: {res.files['table_md']})"
        )
        n_dis += res.n_disagreements
        payload["families"][family] = {
            "count": sset.n_cases,
            "acceptance_rate": acceptance,
            "dataset": dataset,
            "generate_s": gen_s,
            "sweep_wall_s": wall,
            "verifier_disagreements": res.n_disagreements,
            "rows": table["rows"],
            "runs": table["runs"],
            "files": {k: str(v) for k, v in res.files.items()},
        }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(payload, indent=2, default=str))
    print(f"\nwrote {out}")
    return 1 if n_dis else 0


if __name__ == "__main__":
    sys.exit(main())
