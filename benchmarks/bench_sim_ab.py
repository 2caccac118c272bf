"""A/B of ``l2f sim`` settings on one scenario, closed loop: runs alternate between variants.

Each variant is a name and the extra ``l2f sim`` arguments it adds; run ``i`` of every
variant flies before run ``i + 1`` of any, so slow drifts of a shared machine fall on all
variants alike. Per run, from the run's report (its bag's analysis): the flown minimum
pairwise separation, the lowest robustness of a mission on its flown trajectory, the
largest commanded (setpoint) acceleration, the largest setpoint - flown distance, fallback
decisions, failed resolutions, collisions, missed 10 Hz cycles, the resolution latency and
the real-time factor the simulator reached.

Usage::

    python benchmarks/bench_sim_ab.py case_study_4uas --runs 4
        --variant "shipped=" --variant "terminal=--terminal-margin 0.05"
        [--out runs/bench/sim_ab.json] [--keep runs/ab]
"""

from __future__ import annotations

import argparse
import json
import platform
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from l2f_core.model import DoubleIntegrator

ROOT = Path(__file__).resolve().parents[1]
U_MAX = float(DoubleIntegrator().u_max.max())
"""The CA-MPC's input bound per axis [m/s^2]."""


def _variant(text: str) -> tuple[str, list[str]]:
    name, sep, args = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"--variant must be NAME=ARGS, got {text!r}")
    return name, shlex.split(args)


def _fly(scenario: str, extra: list[str], out: Path) -> dict:
    argv = [sys.executable, "-m", "l2f_sim.sim_cli", scenario, "--out", str(out), *extra]
    t = time.perf_counter()
    proc = subprocess.run(argv, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t
    try:
        metrics = json.loads((out / "report.json").read_text())["metrics"]
    except (OSError, KeyError, json.JSONDecodeError):
        return {"ok": False, "exit": proc.returncode, "stderr": proc.stderr[-2000:]}
    vehicles = metrics["vehicles"]

    def worst(key, pick):
        values = [v[key] for v in vehicles if v.get(key) is not None]
        return pick(values) if values else None

    events = metrics["event_counts"]
    return {
        "ok": True,
        "exit": proc.returncode,
        "wall_s": wall,
        "min_separation_m": metrics["min_separation_m"],
        "delta_m": metrics["delta"],
        "lowest_rho_flown_m": worst("rho_flown", min),
        "max_setpoint_accel": worst("max_setpoint_accel", max),
        "max_tracking_error_m": worst("max_tracking_error_m", max),
        "intended_tracking_p99_m": (metrics.get("intended_tracking_m") or {}).get("p99"),
        "fallbacks": events.get("fallback_policy", 0),
        "failed": events.get("resolution_failed", 0),
        "collisions": len(metrics["collisions"]),
        "missed_cycles": sum(c["missed"] for c in metrics["missed_cycles"].values()),
        "real_time_factor": metrics["timing"]["simulator"].get("real_time_factor"),
        "latency_s": metrics["resolution_latency_s"],
        "conflict_duration_s": metrics.get("conflict_duration_s") or {},
        "rejected": events.get("exchange_rejected", 0),
        "timeouts": events.get("exchange_timeout", 0),
    }


def _above(value, bound: float) -> bool:
    return value is not None and value > bound


def _range(rows: list[dict], key: str) -> str:
    values = [r[key] for r in rows if r.get("ok") and r.get(key) is not None]
    if not values:
        return "-"
    return f"{min(values):.3f}-{max(values):.3f}"


def main(argv=None) -> int:
    """Fly, print a table, write JSON."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario", help="scenario name or file")
    p.add_argument("--runs", type=int, default=4, help="runs per variant")
    p.add_argument(
        "--variant",
        type=_variant,
        action="append",
        required=True,
        help="NAME=EXTRA_ARGS for l2f sim (repeat; e.g. 'paper=--paper-campc')",
    )
    p.add_argument("--out", type=Path, default=ROOT / "runs" / "bench" / "sim_ab.json")
    p.add_argument(
        "--keep", type=Path, default=None, help="keep the runs (bags, logs) in this folder"
    )
    args = p.parse_args(argv)
    if args.runs < 1:
        p.error(f"--runs must be >= 1, got {args.runs}")
    names = [name for name, _ in args.variant]
    if len(set(names)) != len(names):
        p.error(f"variant names must differ, got {names}")

    rows: dict[str, list[dict]] = {name: [] for name in names}
    with tempfile.TemporaryDirectory(prefix="l2f-ab-") as tmp:
        work = args.keep if args.keep is not None else Path(tmp)
        for i in range(args.runs):
            for name, extra in args.variant:
                r = _fly(args.scenario, extra, work / f"{name}-{i}")
                rows[name].append(r)
                print(f"[ab] {name} run {i}: {json.dumps(r)}", flush=True)

    summary = {}
    for name, rs in rows.items():
        good = [r for r in rs if r["ok"]]
        delta = good[0]["delta_m"] if good else float("nan")
        summary[name] = {
            "runs": len(rs),
            "completed": len(good),
            "separated": sum(r["min_separation_m"] >= delta for r in good),
            "missions_met": sum(_above(r["lowest_rho_flown_m"], 0.0) for r in good),
            "accel_within_u_max": sum(
                not _above(r["max_setpoint_accel"], U_MAX + 1e-6) for r in good
            ),
            "fallbacks": sum(r["fallbacks"] for r in good),
            "latency_p99_s_median": float(
                np.median([r["latency_s"]["p99"] for r in good if r["latency_s"]] or [np.nan])
            ),
            "conflict_duration_p99_s_median": float(
                np.median(
                    [d["p99"] for r in good if (d := r.get("conflict_duration_s"))] or [np.nan]
                )
            ),
            "rejected": sum(r.get("rejected", 0) for r in good),
            "timeouts": sum(r.get("timeouts", 0) for r in good),
        }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        json.dumps(
            {
                "machine": platform.platform(),
                "scenario": args.scenario,
                "variants": {n: e for n, e in args.variant},
                "runs": rows,
                "summary": summary,
            },
            indent=1,
        )
    )
    print(
        "| variant | separated | missions met | accel <= 5.9 | min sep [m] | lowest rho [m] "
        "| max accel | max tracking [m] | tracking p99 vs intended [m] | fallbacks | rejected "
        "| latency p99 [ms] | conflict duration p99 [ms] | RTF |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, rs in rows.items():
        s = summary[name]
        print(
            f"| {name} | {s['separated']}/{s['runs']} | {s['missions_met']}/{s['runs']} | "
            f"{s['accel_within_u_max']}/{s['runs']} | {_range(rs, 'min_separation_m')} | "
            f"{_range(rs, 'lowest_rho_flown_m')} | {_range(rs, 'max_setpoint_accel')} | "
            f"{_range(rs, 'max_tracking_error_m')} | {_range(rs, 'intended_tracking_p99_m')} | "
            f"{s['fallbacks']} | {s['rejected']} | "
            f"{s['latency_p99_s_median'] * 1e3:.0f} | "
            f"{s['conflict_duration_p99_s_median'] * 1e3:.0f} | "
            f"{_range(rs, 'real_time_factor')} |"
        )
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
