"""How often are the paper's resolutions separated only at the samples?

Definition 1 and the CA-MPC of the paper constrain the 0.1 s samples. Between two samples
the ZOH trajectories are parabolas; two UAS closing at 4 m/s move 0.4 m per step, so
decisions X_NEG at one step and X_POS at the next keep every sample ``delta`` apart while
the vehicles pass through each other in between. This benchmark resolves generated
conflicts with greedy decisions through Algorithm 1's two CA-MPCs, twice on the same cases:

* ``paper``: sampled constraints (the paper);
* ``segment``: ``CampcConfig(segment_separation=True)`` (both ends of every segment on its
  face, rows tightened by the parabola's largest excursion) with opposite-face switches
  bridged (:func:`l2f_core.geometry.bridge_opposite_faces`).

For each it reports the share of cases separated at the samples and the share separated
along the whole trajectory (:func:`l2f_core.geometry.continuous_separation`, 20
points per step), per family and rho/delta.

Usage::

    python benchmarks/bench_segment_separation.py [--cases 200] [--families paper,head_on]
        [--rho-over-delta 0.5,0.95,1.15,1.9] [--out runs/bench/bench_segment_separation.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("l2f_core", "l2f_deconflict"):
    sys.path.insert(0, str(ROOT / "ros2_ws" / "src" / pkg))

from l2f_core.geometry import (  # noqa: E402
    bridge_opposite_faces,
    continuous_separation,
    separation_inf,
)
from l2f_core.model import DoubleIntegrator  # noqa: E402
from l2f_deconflict.campc import CampcConfig, CampcSolver  # noqa: E402
from l2f_deconflict.policies import greedy_decisions  # noqa: E402
from l2f_deconflict.scenarios import generate  # noqa: E402

DELTA = 0.1


def resolve(solvers, x1, x2, rho, segment: bool):
    """Greedy decisions through Algorithm 1's two CA-MPCs: the two trajectories flown."""
    s1, s2 = solvers
    z = x1[:, 0:3] - x2[:, 0:3]
    d = greedy_decisions(z, DELTA)
    if segment:
        d = bridge_opposite_faces(d, z, DELTA)
    r1 = s1.solve(x1, x2, rho, d, DELTA)
    if not r1.status.has_solution:
        return x1, x2
    if r1.zero_slack:
        return r1.states, x2
    r2 = s2.solve(x2, r1.states, rho, d, DELTA)
    return r1.states, (r2.states if r2.status.has_solution else x2)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=200)
    ap.add_argument("--families", default="paper,head_on,crossing")
    ap.add_argument("--rho-over-delta", default="0.5,0.95,1.15,1.9")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--out", default="runs/bench/bench_segment_separation.json")
    args = ap.parse_args(argv)
    model = DoubleIntegrator()
    solvers = {
        seg: tuple(
            CampcSolver(model, 40, prty, config=CampcConfig(segment_separation=seg))
            for prty in (-1, 1)
        )
        for seg in (False, True)
    }
    rows = []
    print(
        f"{'family':10s} {'rho/d':>5s} | {'paper: samples':>14s} {'between':>8s} | "
        f"{'segment: samples':>16s} {'between':>8s}"
    )
    for fam in args.families.split(","):
        ss = generate(fam, args.cases, seed=args.seed)
        for ratio in (float(r) for r in args.rho_over_delta.split(",")):
            row = {"family": fam, "rho_over_delta": ratio, "cases": args.cases}
            t0 = time.perf_counter()
            for seg, label in ((False, "paper"), (True, "segment")):
                at_samples = between = 0
                for i in range(args.cases):
                    a, b = resolve(solvers[seg], ss.x1[i], ss.x2[i], ratio * DELTA, seg)
                    at_samples += np.min(separation_inf(a[:, 0:3], b[:, 0:3])) >= DELTA - 1e-9
                    between += np.min(continuous_separation(a, b, model.dt)) >= DELTA - 1e-6
                row[f"{label}_separated_at_samples"] = at_samples / args.cases
                row[f"{label}_separated_between_samples"] = between / args.cases
            row["wall_s"] = time.perf_counter() - t0
            rows.append(row)
            print(
                f"{fam:10s} {ratio:5.2f} | {row['paper_separated_at_samples']:14.3f} "
                f"{row['paper_separated_between_samples']:8.3f} | "
                f"{row['segment_separated_at_samples']:16.3f} "
                f"{row['segment_separated_between_samples']:8.3f}"
            )
    res = {
        "benchmark": "segment_separation",
        "command": "python benchmarks/bench_segment_separation.py "
        + " ".join(argv or sys.argv[1:]),
        "machine": platform.platform(),
        "delta_m": DELTA,
        "rows": rows,
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
