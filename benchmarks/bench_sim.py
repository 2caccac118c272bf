"""Real-time factor of the l2f_sim fleet world with its controllers in the loop.

Each of ``N`` vehicles (1 m grid, 1 m altitude) tracks its own circle (radius 0.3 m,
0.8 rad/s) with position, velocity and acceleration feed-forward setpoints, so the
controller and the mixer work every tick. Physics at 240 Hz, controller at 48 Hz (the
rates of the gym-pybullet-drones reference run). Two setpoint patterns:

* ``ctrl48``: a setpoint for every vehicle and ``step()`` at every control tick, 48 Hz
  (the loop of the reference, which runs its controller per drone at 48 Hz);
* ``sp10``: setpoints and ``step(0.1)`` at the onboard stack's 10 Hz (controller still at
  48 Hz inside the world), the loop the simulator node runs.

The real-time factor is simulated seconds per wall-clock second over the whole run
(median, min and max of ``--repeats`` runs); the per-call latency of
``set_setpoints + step`` is reported as median and p99, and ``RTF@med`` is the simulated
time per call over the median call latency, a figure less sensitive to other processes
time-slicing this shared machine; ``RTF cpu`` divides by the process's CPU time instead
of wall time (what an idle machine would give). The pass mark (``>=2x``) and ``x ref``
use the wall-clock run median. The
reference figures were measured with gym-pybullet-drones 2.1.0 (cf2x, 240 Hz physics,
48 Hz DSLPIDControl, headless) on this kind of machine (2 cores, shared).

Usage::

    python benchmarks/bench_sim.py [--counts 1 4 10 32] [--sim-seconds 10] [--repeats 3]
        [--force-models per_rotor net_wrench] [--modes ctrl48 sp10] [--out FILE]
        [--profile N]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import platform
import pstats
import sys
import time
from pathlib import Path

import numpy as np

_SRC = Path(__file__).resolve().parents[1] / "ros2_ws" / "src"
if str(_SRC / "l2f_sim") not in sys.path:
    sys.path.insert(0, str(_SRC / "l2f_sim"))

import pybullet  # noqa: E402

from l2f_sim.config import ForceModel, SimConfig  # noqa: E402
from l2f_sim.world import FleetWorld  # noqa: E402

REFERENCE_RTF = {1: 52.0, 4: 15.1, 10: 6.1, 32: 1.95}
"""gym-pybullet-drones 2.1.0 real-time factors on this machine kind (see module docstring)."""

RADIUS = 0.3
OMEGA = 0.8
MODES = {"ctrl48": None, "sp10": 0.1}


def grid(n: int) -> np.ndarray:
    """(n, 3) spawn positions on a 1 m grid at 1 m altitude [m]."""
    side = int(np.ceil(np.sqrt(n)))
    k = np.arange(n)
    return np.column_stack([(k % side) * 1.0, (k // side) * 1.0, np.ones(n)])


def circle_setpoints(centres: np.ndarray, phase: np.ndarray, t: float):
    """Positions, velocities, accelerations (n, 3) of the circles at time t [s]."""
    ang = OMEGA * t + phase
    c, s = np.cos(ang), np.sin(ang)
    zero = np.zeros_like(c)
    pos = centres + RADIUS * np.column_stack([c - 1.0, s, zero])
    vel = RADIUS * OMEGA * np.column_stack([-s, c, zero])
    acc = -RADIUS * OMEGA**2 * np.column_stack([c, s, zero])
    return pos, vel, acc


def run_once(n: int, force_model: ForceModel, period: float | None, sim_seconds: float):
    """Fly n vehicles for sim_seconds.

    Returns (wall-clock RTF, CPU-time RTF, per-call latencies [s], max tracking error [m]).

    The setpoint stream is computed before the timed loop (as the reference run reads its
    targets from a precomputed array); the loop times ``set_setpoints`` + ``step``.
    """
    centres = grid(n)
    phase = np.zeros(n)
    cfg = SimConfig(physics_hz=240, control_hz=48, force_model=force_model)
    with FleetWorld(centres, config=cfg) as world:
        dt = world.control_dt if period is None else period
        n_calls = int(round(sim_seconds / dt))
        stream = [circle_setpoints(centres, phase, k * dt) for k in range(n_calls)]
        lat = np.empty(n_calls)
        cpu0 = time.process_time()
        wall0 = time.perf_counter()
        for k, (pos, vel, acc) in enumerate(stream):
            t0 = time.perf_counter()
            world.set_setpoints(pos, vel, acc)
            world.step(period)
            lat[k] = time.perf_counter() - t0
        wall = time.perf_counter() - wall0
        cpu = time.process_time() - cpu0
        # Tracking check outside the timed loop: the vehicles must have stayed on course.
        pos, _, _ = circle_setpoints(centres, phase, world.time_s)
        worst = float(np.abs(world.positions - pos).max())
        return world.time_s / wall, world.time_s / cpu, lat, worst


def profile(n: int, force_model: ForceModel, sim_seconds: float) -> str:
    """CProfile table (top 15 by own time) of one ctrl48 run."""
    prof = cProfile.Profile()
    prof.enable()
    run_once(n, force_model, None, sim_seconds)
    prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(15)
    return out.getvalue()


def main(argv=None) -> int:
    """Run the benchmark, print the table, write the JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--counts", type=int, nargs="+", default=[1, 4, 10, 32])
    ap.add_argument("--sim-seconds", type=float, default=10.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--force-models",
        nargs="+",
        default=[m.value for m in ForceModel],
        choices=[m.value for m in ForceModel],
    )
    ap.add_argument("--modes", nargs="+", default=list(MODES), choices=list(MODES))
    ap.add_argument("--out", type=Path, default=Path("runs/bench/bench_sim.json"))
    ap.add_argument("--profile", type=int, default=0, help="also profile this fleet size")
    args = ap.parse_args(argv)

    rows = []
    header = (
        f"{'mode':7} {'force model':11} {'N':>3} {'RTF med':>8} {'min':>7} {'max':>7} "
        f"{'call med':>9} {'call p99':>9} {'RTF@med':>8} {'RTF cpu':>8} {'ref RTF':>8} "
        f"{'x ref':>6} {'>=2x':>5} {'err m':>6}"
    )
    print(header)
    print("-" * len(header))
    for mode in args.modes:
        period = MODES[mode]
        for fm_name in args.force_models:
            fm = ForceModel(fm_name)
            for n in args.counts:
                rtfs, cpu_rtfs, lats, errs = [], [], [], []
                for _ in range(args.repeats):
                    rtf, cpu_rtf, lat, err = run_once(n, fm, period, args.sim_seconds)
                    rtfs.append(rtf)
                    cpu_rtfs.append(cpu_rtf)
                    lats.append(lat)
                    errs.append(err)
                lat_all = np.concatenate(lats)
                ref = REFERENCE_RTF.get(n)
                med = float(np.median(rtfs))
                sim_per_call = period if period is not None else 1.0 / 48
                # Robust to time slicing by other processes on a shared machine.
                rtf_call = sim_per_call / float(np.median(lat_all))
                row = {
                    "mode": mode,
                    "force_model": fm.value,
                    "n_vehicles": n,
                    "physics_hz": 240,
                    "control_hz": 48,
                    "setpoint_period_s": period if period is not None else 1.0 / 48,
                    "sim_seconds": args.sim_seconds,
                    "repeats": args.repeats,
                    "rtf_median": med,
                    "rtf_min": float(np.min(rtfs)),
                    "rtf_max": float(np.max(rtfs)),
                    "rtf_runs": [float(r) for r in rtfs],
                    "cpu_rtf_median": float(np.median(cpu_rtfs)),
                    "cpu_rtf_runs": [float(r) for r in cpu_rtfs],
                    "call_s_median": float(np.median(lat_all)),
                    "call_s_p99": float(np.percentile(lat_all, 99)),
                    "rtf_at_median_call": rtf_call,
                    "reference_rtf": ref,
                    "speedup_vs_reference": med / ref if ref else None,
                    "meets_2x_target": (med >= 2.0 * ref) if ref else None,
                    "cpu_speedup_vs_reference": float(np.median(cpu_rtfs)) / ref if ref else None,
                    "tracking_error_inf_m": float(np.max(errs)),
                }
                rows.append(row)
                ref_s = f"{ref:8.2f}" if ref else f"{'-':>8}"
                x_s = f"{med / ref:6.1f}" if ref else f"{'-':>6}"
                ok_s = ("yes" if med >= 2.0 * ref else "NO") if ref else "-"
                print(
                    f"{mode:7} {fm.value:11} {n:3d} {med:8.1f} {min(rtfs):7.1f} "
                    f"{max(rtfs):7.1f} {1e3 * row['call_s_median']:7.3f}ms "
                    f"{1e3 * row['call_s_p99']:7.3f}ms {rtf_call:8.1f} "
                    f"{row['cpu_rtf_median']:8.1f} {ref_s} {x_s} {ok_s:>5} "
                    f"{row['tracking_error_inf_m']:6.3f}",
                    flush=True,
                )
    result = {
        "benchmark": "bench_sim",
        "python": platform.python_version(),
        "numpy": np.__version__,
        "pybullet_api_version": pybullet.getAPIVersion(),
        "machine": platform.machine(),
        "processor_count_note": "shared 2-core machine; timings vary by about +-20 %",
        "reference": "gym-pybullet-drones 2.1.0, cf2x, 240 Hz physics, 48 Hz DSLPIDControl",
        "results": rows,
    }
    if args.profile:
        fm = ForceModel(args.force_models[0])
        text = profile(args.profile, fm, min(args.sim_seconds, 5.0))
        print(f"\ncProfile, ctrl48, {fm.value}, N={args.profile}:\n{text}")
        result["profile_top"] = text
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
