"""How much a fleet's verdict depends on the last bits of floating-point arithmetic.

The same in-process fleets (:func:`l2f_deconflict.protocol.fleet_sim.run_fleet`, N UAS
converging on one point, ``converging_fleet(n, seed)``) are flown twice, in two worker
processes that differ only in the arithmetic numpy and OpenBLAS dispatch to:

* ``default``: whatever this CPU selects (AVX-512 or AVX2 + FMA kernels);
* ``narrowed``: numpy's dispatch limited to the x86-64-v2 baseline
  (``NPY_DISABLE_CPU_FEATURES``), OpenBLAS's Sandybridge kernels (no FMA) on one thread.

Per case and seed the verdict is "every pair stayed >= delta apart between samples".
Reported per case: the separation rate on each path, how many seeds' verdicts flip
between the paths, and how many seeds' minimum separations differ at all. A rate that
holds on both paths is a property of the method; which seed separates, where the verdicts
flip, is rounding.

Cases (``--cases``):

* ``converging`` (default): the shipped margins with ``avoid_others=16``,
  ``others_rule="nearest"``, the smooth CA-MPC, rho 0.19 m, 10 s, for each ``--sizes`` N;
* ``comparisons``: the settings compared by ``test_protocol_fleet.py`` (candidate search,
  the high's weight of further peers, the rule for adding further peers, candidate
  scoring, screening for a low that separates alone), with their LP-solve totals.

Usage::

    python benchmarks/bench_arithmetic_paths.py [--cases converging|comparisons]
        [--sizes 6,8] [--seeds 50] [--out FILE]

Writes JSON (default ``runs/bench/arithmetic_paths.json``) and prints a table.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

from l2f_tools.arithmetic import NARROWED_ENV  # noqa: E402

DELTA = 0.1
SHIPPED = dict(
    separation_margin=0.04,
    tube_margin=0.02,
    segment_separation=True,
    avoid_others=3,
    candidate_search=4,
)


def _cases(kind: str, sizes: list[int]) -> dict[str, dict]:
    """Cases by name: fleet size ``n``, ProtocolConfig fields, smooth CA-MPC or not."""
    if kind == "converging":
        wide = {**SHIPPED, "avoid_others": 16, "others_rule": "nearest"}
        return {f"converging_{n}": {"n": n, "cfg": wide, "smooth": True} for n in sizes}
    wide = {**SHIPPED, "avoid_others": 16}
    return {
        "search_on": {"n": 6, "cfg": {**SHIPPED, "others_weight_high": 1.0}, "smooth": False},
        "search_off": {
            "n": 6,
            "cfg": {**SHIPPED, "others_weight_high": 1.0, "candidate_search": 0},
            "smooth": False,
        },
        "others_weight_high_1.0": {
            "n": 6,
            "cfg": {**wide, "others_rule": "nearest", "others_weight_high": 1.0},
            "smooth": True,
        },
        "others_weight_high_0.3": {
            "n": 6,
            "cfg": {**wide, "others_rule": "nearest", "others_weight_high": 0.3},
            "smooth": True,
        },
        "others_rule_violated": {
            "n": 6, "cfg": {**wide, "others_rule": "violated"}, "smooth": True
        },
        "others_rule_nearest": {"n": 6, "cfg": {**wide, "others_rule": "nearest"}, "smooth": True},
        "scoring_flown": {
            "n": 6,
            "cfg": {**SHIPPED, "others_rule": "nearest", "candidate_scoring": "flown"},
            "smooth": True,
        },
        "scoring_lp": {
            "n": 6,
            "cfg": {**SHIPPED, "others_rule": "nearest", "candidate_scoring": "lp"},
            "smooth": True,
        },
        "alone_first_off": {
            "n": 4,
            "cfg": {**SHIPPED, "adopt_when_clear": True, "search_alone_first": False},
            "smooth": True,
        },
        "alone_first_on": {
            "n": 4,
            "cfg": {**SHIPPED, "adopt_when_clear": True, "search_alone_first": True},
            "smooth": True,
        },
    }


def _worker(cases: dict[str, dict], seeds: list[int], out: Path) -> None:
    """Fly every case and seed in this process and write the raw results to ``out``."""
    for pkg in ("l2f_core", "l2f_deconflict"):
        sys.path.insert(0, str(ROOT / "ros2_ws" / "src" / pkg))
    from l2f_deconflict.campc import CampcConfig
    from l2f_deconflict.protocol import ProtocolConfig
    from l2f_deconflict.protocol.fleet_sim import FleetSimConfig, converging_fleet, run_fleet

    base = ProtocolConfig(uas_id=1, priority=1, delta=DELTA)
    results: dict[str, list[dict]] = {}
    for name, case in cases.items():
        rows = results.setdefault(name, [])
        for seed in seeds:
            plans = {u: replace(s, rho=0.19) for u, s in converging_fleet(case["n"], seed).items()}
            ids = sorted(plans)
            cfg = replace(base, **case["cfg"])
            campc = CampcConfig.smooth() if case["smooth"] else None
            run = run_fleet(plans, cfg, FleetSimConfig(duration_s=10.0), campc)
            sep = min(
                run.pair_min_separation(a, b, True)
                for i, a in enumerate(ids)
                for b in ids[i + 1 :]
            )
            agents = run.agents.values()
            rows.append(
                {
                    "seed": seed,
                    "min_separation_m": float(sep),
                    "separated": bool(sep >= DELTA),
                    "max_tube_excess_m": float(max(run.tube_excess(u) for u in ids)),
                    "lp_solves": int(sum(a.stats.counts["lp_solves"] for a in agents)),
                    "others_added": int(sum(a.stats.counts["others_added"] for a in agents)),
                }
            )
    out.write_text(json.dumps(results))


def compare(default: dict[str, list[dict]], narrowed: dict[str, list[dict]]) -> dict:
    """Per case: rates on each path, verdict flips and differing outcomes between them."""
    summary = {}
    for name, rows in default.items():
        other = {r["seed"]: r for r in narrowed[name]}
        flips = [r["seed"] for r in rows if r["separated"] != other[r["seed"]]["separated"]]
        differ = [
            r["seed"]
            for r in rows
            if abs(r["min_separation_m"] - other[r["seed"]]["min_separation_m"]) > 1e-9
        ]
        summary[name] = {
            "seeds": len(rows),
            "separated_default": sum(r["separated"] for r in rows),
            "separated_narrowed": sum(r["separated"] for r in narrowed[name]),
            "verdict_flips": len(flips),
            "flipped_seeds": flips,
            "outcomes_differ": len(differ),
            "lp_solves_default": sum(r["lp_solves"] for r in rows),
            "lp_solves_narrowed": sum(r["lp_solves"] for r in narrowed[name]),
        }
    return summary


def main(argv: list[str] | None = None) -> int:
    """Run both paths, compare, write JSON, print the table."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", choices=("converging", "comparisons"), default="converging")
    ap.add_argument("--sizes", default="6,8", help="fleet sizes of the converging case")
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "bench" / "arithmetic_paths.json")
    ap.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.seeds < 1:
        ap.error(f"--seeds must be >= 1, got {args.seeds}")
    try:
        sizes = [int(s) for s in args.sizes.split(",")]
    except ValueError:
        ap.error(f"--sizes must be comma-separated integers, got {args.sizes!r}")
    if any(n < 2 for n in sizes):
        ap.error(f"--sizes must be >= 2 UAS each, got {args.sizes!r}")
    cases = _cases(args.cases, sizes)
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    if args.worker:
        _worker(cases, seeds, args.worker)
        return 0

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        procs, outs = {}, {}
        for path, extra in (("default", {}), ("narrowed", NARROWED_ENV)):
            outs[path] = Path(tmp) / f"{path}.json"
            cmd = [sys.executable, __file__, *(argv or sys.argv[1:]), "--worker", str(outs[path])]
            procs[path] = subprocess.Popen(cmd, env={**os.environ, **extra})
        for path, proc in procs.items():
            if proc.wait() != 0:
                print(f"worker {path!r} failed (exit {proc.returncode})", file=sys.stderr)
                return 1
        raw = {path: json.loads(out.read_text()) for path, out in outs.items()}
    summary = compare(raw["default"], raw["narrowed"])
    report = {
        "benchmark": "arithmetic_paths",
        "cases": args.cases,
        "seeds": seeds,
        "narrowed_env": NARROWED_ENV,
        "machine": {
            "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(),
        },
        "wall_s": time.perf_counter() - t0,
        "summary": summary,
        "runs": raw,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1))
    print(f"{'case':<26} {'sep default':>12} {'sep narrowed':>13} {'flips':>6} {'differ':>7}")
    for name, s in summary.items():
        n = s["seeds"]
        print(
            f"{name:<26} {s['separated_default']:>8}/{n:<3} {s['separated_narrowed']:>9}/{n:<3}"
            f" {s['verdict_flips']:>6} {s['outcomes_differ']:>7}"
        )
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
