"""Benchmark of the multi-UAS method's parts: each one switched off, on the same fleets.

Every variant flies the same traffic in the lockstep harness of ``./l2f fleet`` (the
families' generators at their defaults, the run's seed drawing the jitter; double
integrator; ``--delay-ms`` and ``--loss`` set the link as ``./l2f fleet`` does): the
method's defaults (``all``), then each of its parts
switched off alone (``MultiConfig`` fields), then all of them:

* ``semicircular``: ``keep_right=0, sectors_per_level=1``, levels by the semicircular
  rule alone, on the plan's track;
* ``no_lanes``: ``lanes=False``, every UAS on its plan;
* ``no_lane_changes``: ``lane_changes=False``, no other lane of the tube before an LP;
* ``no_wait``: ``patience_steps`` beyond the horizon, every conflict goes to the LP;
* ``no_restarts``: ``face_restarts=0``, only the faces of the intended window;
* ``no_backoff``: ``hold_backoff=1``, a UAS that holds searches again every cycle;
* ``none``: no lanes, no lane changes, no wait, no restarts, no back-off;

and, when named in ``--variants``, ``budget_2``, ``budget_4``, ``budget_8``:
``cycle_lp_budget`` 2, 4, 8, a search cut into cycles of that many LP solves (the
default runs it to its end in one cycle); ``silent_0.5s``, ``silent_2s``:
``silent_after_s`` 0.5, 2, a peer unheard that long is avoided along its last path
until heard again.

Per variant and cell (family, N) over the seeds: the share of runs keeping delta, the
share of UAS inside their tube at every sample, runs with every goal reached, deadlocks,
the smallest separation [m], the mean completion over the plans' duration, and CPU per
UAS per cycle (median of the runs' p50, largest p99) [ms].

Usage::

    python benchmarks/bench_multi_ablation.py [--variants all,semicircular,...]
        [--families circle_swap,sphere_swap,corridors]
        [--sizes 8,16] [--seeds 3] [--delay-ms 0] [--loss 0] [--workers 2]
        [--out runs/bench/bench_multi_ablation.json]
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("l2f_core", "l2f_deconflict", "l2f_planner", "l2f_sim"):
    sys.path.insert(0, str(ROOT / "ros2_ws" / "src" / pkg))

from l2f_sim.lockstep.campaign import scenario_plans, write_json  # noqa: E402
from l2f_sim.lockstep.harness import HarnessConfig, fly  # noqa: E402
from l2f_sim.lockstep.metrics import run_metrics  # noqa: E402
from l2f_sim.lockstep.protocol_methods import ProtocolMethod  # noqa: E402

PARTS = {
    "all": {},
    "semicircular": {"keep_right": 0.0, "sectors_per_level": 1},
    "no_lanes": {"lanes": False},
    "no_lane_changes": {"lane_changes": False},
    "no_wait": {"patience_steps": 1000},
    "no_restarts": {"face_restarts": 0},
    "no_backoff": {"hold_backoff": 1},
    "none": {
        "lanes": False,
        "lane_changes": False,
        "patience_steps": 1000,
        "face_restarts": 0,
        "hold_backoff": 1,
    },
}

SETTINGS = {f"budget_{b}": {"cycle_lp_budget": b} for b in (2, 4, 8)}
SETTINGS.update({f"silent_{s}s": {"silent_after_s": float(s)} for s in (0.5, 2)})
"""Variants of a setting, not a part: run only when named."""
VARIANTS = {**PARTS, **SETTINGS}


def _run(job: tuple[str, str, int, HarnessConfig]) -> tuple[str, str, dict]:
    variant, scenario, seed, harness = job
    plans, delta = scenario_plans(scenario, seed)
    run = fly(plans, ProtocolMethod("multi", VARIANTS[variant]), delta, seed, harness)
    return variant, scenario, {**run_metrics(run, plans, delta), "uas": len(plans), "delta": delta}


def _cell(runs: list[dict]) -> dict:
    delta = runs[0]["delta"]
    done = [r["completion_s"] / r["plan_duration_s"] for r in runs if r["completion_s"]]
    return {
        "runs": len(runs),
        "separated": float(np.mean([r["min_separation_m"] >= delta for r in runs])),
        "tubes_kept": sum(r["missions_kept"] for r in runs) / sum(r["uas"] for r in runs),
        "all_reached": float(np.mean([r["reached"] == r["uas"] for r in runs])),
        "deadlocks": int(sum(bool(r["deadlock"]) for r in runs)),
        "min_separation_m": float(min(r["min_separation_m"] for r in runs)),
        "completion_over_plan": float(np.mean(done)) if done else None,
        "cpu_p50_ms": float(np.median([r["cpu_ms_per_uas_cycle"]["p50"] for r in runs])),
        "cpu_p99_ms": float(max(r["cpu_ms_per_uas_cycle"]["p99"] for r in runs)),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", default=",".join(PARTS))
    ap.add_argument("--families", default="circle_swap,sphere_swap,corridors")
    ap.add_argument("--sizes", default="8,16")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--delay-ms", type=float, default=0.0)
    ap.add_argument("--loss", type=float, default=0.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "runs/bench/bench_multi_ablation.json")
    args = ap.parse_args(argv)
    if args.seeds < 1 or args.workers < 1:
        ap.error(f"--seeds and --workers must be >= 1, got {args.seeds} and {args.workers}")
    variants = args.variants.split(",")
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        ap.error(f"--variants: unknown {', '.join(unknown)} (known: {', '.join(VARIANTS)})")
    harness = HarnessConfig(delay_s=args.delay_ms / 1e3, loss=args.loss)
    cells = [f"{f}:n={int(n)}" for f in args.families.split(",") for n in args.sizes.split(",")]
    jobs = [(v, c, s, harness) for v in variants for c in cells for s in range(args.seeds)]
    t0 = time.perf_counter()
    results: dict = {}
    with ProcessPoolExecutor(args.workers) as pool:
        for variant, scenario, metrics in pool.map(_run, jobs):
            results.setdefault(variant, {}).setdefault(scenario, []).append(metrics)
    rows = [{"variant": v, "scenario": c, **_cell(results[v][c])} for c in cells for v in variants]
    print(f"{'scenario':22s} {'variant':12s} sep  tubes reach deadl min_sep compl p50 p99")
    for r in rows:
        compl = f"{r['completion_over_plan']:.2f}" if r["completion_over_plan"] else "-"
        print(
            f"{r['scenario']:22s} {r['variant']:12s} {r['separated']:.2f} {r['tubes_kept']:.2f}"
            f"  {r['all_reached']:.2f}  {r['deadlocks']:3d}   {r['min_separation_m']:.3f}"
            f"  {compl} {r['cpu_p50_ms']:.1f} {r['cpu_p99_ms']:.0f}"
        )
    doc = {
        "benchmark": "multi_ablation",
        "variants": {v: VARIANTS[v] for v in variants},
        "seeds": args.seeds,
        "link": {"delay_ms": args.delay_ms, "loss": args.loss},
        "rows": rows,
        "wall_s": time.perf_counter() - t0,
        "host": {"machine": platform.machine(), "python": platform.python_version()},
    }
    print(write_json(args.out, doc))
    return 0


if __name__ == "__main__":
    sys.exit(main())
