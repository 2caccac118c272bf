"""Benchmark of ``l2f sim``: the whole closed loop over DDS, as fast as it keeps up.

For each fleet size ``n`` it flies the ``circle_swap`` scenario (``--set n=N``, without
deconfliction by default: plan followers, so the figure is the simulator + DDS + nodes'
cost, not the CA-MPC's) with ``--real-time-factor 0`` (lockstep, as fast as possible) and
reports: wall time of the whole command (planning, process start, flight, analysis), the
time until the simulated clock started (node start-up), the flight's wall time and its
real-time factor (simulated s / wall s, from the simulator's ``sim_finished`` event),
steps that waited out the lockstep timeout, and the number of node processes.

Usage::

    python benchmarks/bench_sim_closed_loop.py [--n 2 4] [--repeats 1] [--deconfliction]
        [--real-time-factor 0] [--compose [--uas-per-host K]] [--executor events|single]
        [--sim-arg=--avoid-others=16 ...] [--scenario circle_swap]
        [--out runs/bench/sim_closed_loop.json]

With ``--deconfliction --real-time-factor 1`` (the protocol has wall-clock timeouts: real
time) it is the fleet-scaling benchmark of the deconfliction graph: per fleet size also the
flown minimum separation, the share of 10 Hz setpoint cycles missed and the resolution
latency p50 / p99 (conflict revealed by a look-ahead or cycle -> revision adopted, wall clock).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _one(
    n: int,
    deconfliction: bool,
    work: Path,
    rtf: float = 0.0,
    compose=False,
    executor=None,
    uas_per_host: int = 1,
    sim_args: tuple[str, ...] = (),
    scenario: str = "circle_swap",
) -> dict:
    out = work / f"n{n}-{time.monotonic_ns()}"
    argv = [
        sys.executable,
        "-m",
        "l2f_sim.sim_cli",
        scenario,
        "--set",
        f"n={n}",
        "--real-time-factor",
        str(rtf),
        "--out",
        str(out),
    ]
    if not deconfliction:
        argv.append("--no-deconfliction")
    if compose:
        argv += ["--compose", "--uas-per-host", str(uas_per_host)]
    argv += list(sim_args)
    env = dict(os.environ)
    if executor:
        env["L2F_EXECUTOR"] = executor
    t0 = time.perf_counter()
    done = subprocess.run(argv, capture_output=True, text=True, timeout=900, env=env)
    wall = time.perf_counter() - t0
    if not (out / "report.json").is_file():
        raise RuntimeError(f"n={n}: exit {done.returncode}\n{done.stdout}\n{done.stderr}")
    report = json.loads((out / "report.json").read_text())  # also for a run that timed out
    sim = report["metrics"]["timing"]["simulator"]
    log = (out / "logs" / "simulator.log").read_text(errors="replace")
    started = re.search(r"clock started after ([0-9.]+) s", log)
    return {
        "n": n,
        "outcome": report["outcome"],
        "nodes": len(report["nodes"]),
        "command_wall_s": wall,
        "plan_wall_s": report["plan"].get("wall_time_s"),
        "clock_start_wait_s": float(started.group(1)) if started else None,
        "flight_wall_s": sim.get("wall_time_s"),
        "sim_time_s": sim.get("sim_time_s"),
        "real_time_factor": sim.get("real_time_factor")
        or report["metrics"]["timing"].get("real_time_factor"),
        "late_steps": sim.get("late_steps"),
        "collisions": len(report["metrics"]["collisions"]),
        "min_separation_m": report["metrics"]["min_separation_m"],
        "separated": report["metrics"]["min_separation_m"] >= report["delta_m"],
        "missed_cycle_share": _missed_share(report["metrics"].get("missed_cycles") or {}),
        "latency_p50_ms": _ms(report["metrics"].get("resolution_latency_s"), "p50"),
        "latency_p99_ms": _ms(report["metrics"].get("resolution_latency_s"), "p99"),
        "exchanges": (report["metrics"].get("resolution_latency_s") or {}).get("count", 0),
        "tracking_p99_mm": _ms(report["metrics"].get("intended_tracking_m"), "p99"),
        "events": report["metrics"]["event_counts"],
    }


def _missed_share(cycles: dict) -> float | None:
    total = sum(c["cycles"] for c in cycles.values())
    return sum(c["missed"] for c in cycles.values()) / total if total else None


def _ms(latency: dict | None, key: str) -> float | None:
    return latency[key] * 1e3 if latency else None


def main(argv=None) -> int:
    """Run the benchmark; prints a table and writes JSON."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, nargs="+", default=[2, 4], help="fleet sizes")
    p.add_argument("--repeats", type=int, default=1)
    p.add_argument("--deconfliction", action="store_true", help="with the CA-MPC nodes")
    p.add_argument("--compose", action="store_true", help="one process per UAS (uas_host)")
    p.add_argument(
        "--uas-per-host",
        type=int,
        default=1,
        help="with --compose: UAS per uas_host process (shared look-ahead and /clock)",
    )
    p.add_argument(
        "--real-time-factor",
        type=float,
        default=0.0,
        help="0: lockstep as fast as possible; 1: real time (use it with --deconfliction)",
    )
    p.add_argument(
        "--executor",
        choices=("events", "single"),
        default=None,
        help="L2F_EXECUTOR of every node (default: the nodes' default, single)",
    )
    p.add_argument(
        "--sim-arg",
        action="append",
        default=[],
        help="passed on to l2f sim, e.g. --sim-arg=--avoid-others=16 (repeatable)",
    )
    p.add_argument(
        "--scenario",
        default="circle_swap",
        help="a generator scenario taking --set n=N (name or file, e.g. a copy with other "
        "settings)",
    )
    p.add_argument("--out", type=Path, default=ROOT / "runs" / "bench" / "sim_closed_loop.json")
    args = p.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory(prefix="l2f-bench-sim-") as tmp:
        for n in args.n:
            for _ in range(args.repeats):
                rows.append(
                    _one(
                        n,
                        args.deconfliction,
                        Path(tmp),
                        args.real_time_factor,
                        args.compose,
                        args.executor,
                        args.uas_per_host,
                        tuple(args.sim_arg),
                        args.scenario,
                    )
                )
    summary = {}
    for n in args.n:
        mine = [r for r in rows if r["n"] == n]
        keys = (
            "command_wall_s",
            "clock_start_wait_s",
            "flight_wall_s",
            "real_time_factor",
            "min_separation_m",
            "missed_cycle_share",
            "latency_p50_ms",
            "latency_p99_ms",
            "tracking_p99_mm",
        )
        summary[str(n)] = {
            k: float(np.median([r[k] for r in mine]))
            for k in keys
            if all(r.get(k) is not None for r in mine)
        }
        summary[str(n)]["all_separated"] = all(r["separated"] for r in mine)
    result = {
        "benchmark": "sim_closed_loop",
        "deconfliction": args.deconfliction,
        "real_time_factor_requested": args.real_time_factor,
        "compose": args.compose,
        "uas_per_host": args.uas_per_host if args.compose else None,
        "executor": args.executor or "default (single)",
        "sim_args": args.sim_arg,
        "scenario": args.scenario,
        "host": platform.node(),
        "python": platform.python_version(),
        "runs": rows,
        "median": summary,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    print(
        f"{'n':>3} {'nodes':>5} {'command [s]':>11} {'start [s]':>9} {'flight [s]':>10} "
        f"{'RTF':>6} {'late':>4} {'min sep':>7} {'missed':>6} {'lat p50':>7} {'lat p99':>7} "
        f"{'track p99 [mm]':>14}  (medians of {args.repeats})"
    )
    for n in args.n:
        mine = [r for r in rows if r["n"] == n]
        s = summary[str(n)]
        print(
            f"{n:>3} {mine[0]['nodes']:>5} {s.get('command_wall_s', float('nan')):>11.1f} "
            f"{s.get('clock_start_wait_s', float('nan')):>9.1f} "
            f"{s.get('flight_wall_s', float('nan')):>10.2f} "
            f"{s.get('real_time_factor', float('nan')):>6.2f} "
            f"{max(r['late_steps'] or 0 for r in mine):>4} "
            f"{s.get('min_separation_m', float('nan')):>7.3f} "
            f"{s.get('missed_cycle_share', float('nan')):>6.3f} "
            f"{s.get('latency_p50_ms', float('nan')):>7.1f} "
            f"{s.get('latency_p99_ms', float('nan')):>7.1f} "
            f"{s.get('tracking_p99_mm', float('nan')):>14.1f}"
        )
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
