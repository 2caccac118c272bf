"""Benchmark of the multi-UAS method against the shipped pairwise protocol on converging fleets.

``converging_fleet(n, seed)`` (n UAS on a 1.5 m circle crossing its centre at once,
rho 0.19 m) flown 10 s in process (:func:`~l2f_deconflict.protocol.fleet_sim.run_fleet`,
zero latency, perfect tracking) by :class:`~l2f_deconflict.multi.MultiAgent` s and, where
asked, by the pairwise protocol with the shipped settings (separation margin 0.04 m,
tube margin 0.02 m, segment separation, 16 further peers, candidate search 4). Per
method and n over the seeds:

* ``separated``: runs whose every pair kept ``delta`` (0.1 m, inf-norm) between samples;
* ``at_goal``: runs whose every UAS ends within ``GOAL_TOLERANCE_M`` of its goal;
* ``min_separation``: the smallest pairwise distance of each run [m];
* ``tube_excess_max``: largest ``|p - plan p|_inf - rho`` of any run [m]; ``in_tubes``:
  runs whose every UAS stayed in its tube;
* ``cpu_per_uas_cycle_ms``: p50 / p99 / max of the process time of one UAS' cycle
  (multi: each ``tick``; pairwise: each UAS' cycle with its exchange, wall time);
* the multi method's counts (LP solves, extensions, revisions, tube exits and layers,
  holds, fallbacks, cycles with nothing clear).

Usage::

    python benchmarks/bench_multi.py [--n 6 8 12 16] [--seeds 20] [--pairwise 6 8 12 16]
        [--out runs/bench/bench_multi.json]

(``--n`` with no value: no multi cell.)
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("l2f_core", "l2f_deconflict"):
    sys.path.insert(0, str(ROOT / "ros2_ws" / "src" / pkg))

from l2f_deconflict.multi import MultiConfig, make_multi_agents  # noqa: E402
from l2f_deconflict.protocol import ProtocolConfig  # noqa: E402
from l2f_deconflict.protocol.fleet_sim import (  # noqa: E402
    FleetSimConfig,
    converging_fleet,
    run_fleet,
)

DELTA = 0.1
RHO = 0.19
GOAL_TOLERANCE_M = 0.2
SHIPPED_PAIRWISE = dict(
    separation_margin=0.04,
    tube_margin=0.02,
    segment_separation=True,
    avoid_others=16,
    candidate_search=4,
)
"""The pairwise protocol's settings compared with."""


def fly(method: str, n: int, seed: int) -> dict:
    """One converging fleet flown by ``method`` ("multi" or "pairwise"): its figures."""
    plans = {u: replace(s, rho=RHO) for u, s in converging_fleet(n, seed).items()}
    sim = FleetSimConfig(duration_s=10.0, warm_up=True)
    if method == "multi":
        base = MultiConfig(uas_id=1, priority=1, delta=DELTA)
        run = run_fleet(plans, base, sim, agents=make_multi_agents(plans, base))
        cpu = np.concatenate([a.cycle_cpu_s for a in run.agents.values()])
    else:
        base = ProtocolConfig(uas_id=1, priority=1, delta=DELTA, **SHIPPED_PAIRWISE)
        run = run_fleet(plans, base, sim)
        cpu = np.asarray(run.cycle_wall_s)
    ids = sorted(plans)
    sep = min(run.pair_min_separation(a, b, True) for a in ids for b in ids if a < b)
    goal = max(
        float(np.max(np.abs(run.flown[u][max(run.flown[u])][0:3] - plans[u].states[-1, 0:3])))
        for u in ids
    )
    counts = Counter()
    for a in run.agents.values():
        counts.update(a.stats.counts)
    keep = (
        "lp_solves",
        "extended",
        "adopted",
        "tube_exits",
        "layered",
        "held",
        "lag_changes",
        "fallbacks",
        "uncleared",
        "swaps",
    )
    return {
        "seed": seed,
        "min_separation": sep,
        "separated": bool(sep >= DELTA),
        "goal_error": goal,
        "at_goal": bool(goal <= GOAL_TOLERANCE_M),
        "tube_excess": max(run.tube_excess(u) for u in ids),
        "cpu_ms": (1e3 * cpu).tolist(),
        "counts": {k: int(counts[k]) for k in keep if k in counts},
    }


def summary(runs: list[dict]) -> dict:
    """Rates and percentiles of one (method, n) cell."""
    cpu = np.concatenate([r["cpu_ms"] for r in runs])
    counts = Counter()
    for r in runs:
        counts.update(r["counts"])
    return {
        "runs": len(runs),
        "separated": sum(r["separated"] for r in runs),
        "at_goal": sum(r["at_goal"] for r in runs),
        "min_separation": [round(r["min_separation"], 4) for r in runs],
        "tube_excess_max": round(max(r["tube_excess"] for r in runs), 3),
        "in_tubes": sum(r["tube_excess"] <= 1e-6 for r in runs),
        "cpu_per_uas_cycle_ms": {
            "p50": round(float(np.percentile(cpu, 50)), 3),
            "p99": round(float(np.percentile(cpu, 99)), 3),
            "max": round(float(cpu.max()), 3),
        },
        "counts": dict(counts),
    }


def main(argv=None) -> None:
    """Run the cells asked for and write the JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="*", default=[6, 8, 12, 16])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--pairwise", type=int, nargs="*", default=[6, 8])
    ap.add_argument("--out", default="runs/bench/bench_multi.json")
    args = ap.parse_args(argv)
    cells = [("multi", n) for n in args.n] + [("pairwise", n) for n in args.pairwise]
    result = {
        "host": platform.node(),
        "python": platform.python_version(),
        "seeds": args.seeds,
        "delta": DELTA,
        "rho": RHO,
        "cells": {},
    }
    for method, n in cells:
        t0 = time.process_time()
        runs = [fly(method, n, seed) for seed in range(args.seeds)]
        cell = summary(runs)
        cell["cpu_s"] = round(time.process_time() - t0, 1)
        result["cells"][f"{method}/{n}"] = cell
        print(
            f"{method:8s} n={n:2d}: delta kept {cell['separated']}/{cell['runs']}, "
            f"at goal {cell['at_goal']}/{cell['runs']}, "
            f"cpu/UAS/cycle p50 {cell['cpu_per_uas_cycle_ms']['p50']:.2f} ms "
            f"p99 {cell['cpu_per_uas_cycle_ms']['p99']:.2f} ms "
            f"({cell['cpu_s']} s)",
            flush=True,
        )
    out = ROOT / args.out if not Path(args.out).is_absolute() else Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
