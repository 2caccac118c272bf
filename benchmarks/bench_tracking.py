"""Can the simulated Crazyflie fly what the CA-MPC asks for? Tracking error of revisions.

Generated conflicts are resolved by ``greedy`` (the paper's CA-MPC LP, which has no cost
on the inputs), ``greedy-smooth`` and ``greedy-smooth-rate`` (the same slack optimum, inputs
close to the plan's, without / with a rate term). UAS 1's revised trajectory is then flown
by one PyBullet Crazyflie (cf2x, 240 Hz physics, 48 Hz cascaded controller) from 10 Hz
full-state setpoints (position, velocity, acceleration of the revision at each step;
``SetpointHold.EXTRAPOLATE``, which reproduces the ZOH trajectory exactly between
setpoints) and the largest inf-norm distance between the vehicle and the revision is
recorded, for the default controller gains and two stiffer position loops. Beside it, the
improvement: the vehicle follows the whole revision (``FleetWorld.set_trajectory``, the
simulator's ``track_intended``), evaluated at every control tick with its horizontal
acceleration previewed by the attitude loop's lag (``SimConfig.lateral_lead_s``).

This is the number a separation margin has to cover (``deconfliction.separation_margin``
and ``tube_margin`` of a scenario).

Usage::

    python benchmarks/bench_tracking.py [--cases 10] [--family paper]
        [--out runs/bench/bench_tracking.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("l2f_core", "l2f_deconflict", "l2f_sim"):
    sys.path.insert(0, str(ROOT / "ros2_ws" / "src" / pkg))

from l2f_core.model import DoubleIntegrator  # noqa: E402
from l2f_deconflict.case import ConflictCase  # noqa: E402
from l2f_deconflict.registry import make_pipeline  # noqa: E402
from l2f_deconflict.scenarios import generate  # noqa: E402
from l2f_sim.config import SetpointHold, SimConfig  # noqa: E402
from l2f_sim.controller import ControllerGains  # noqa: E402
from l2f_sim.trajectory import ZohTrajectory  # noqa: E402
from l2f_sim.world import FleetWorld  # noqa: E402

PIPELINES = ("greedy", "greedy-smooth", "greedy-smooth-rate")
ALTITUDE = np.array([0.0, 0.0, 2.0])  # flown 2 m higher: well clear of the ground plane


def gains_for(wn: float | None) -> ControllerGains | None:
    """Position loop of natural frequency ``wn`` [rad/s], damping 0.9 (None: defaults)."""
    if wn is None:
        return None
    return ControllerGains(kp=np.full(3, wn * wn), kv=np.full(3, 1.8 * wn))


def fly(x: np.ndarray, u: np.ndarray, gains, follow: bool = False, substeps: int = 4) -> float:
    """Largest tracking error [m] of one vehicle flying states ``x`` / inputs ``u``.

    From 10 Hz setpoints, or following the whole trajectory (``follow``).
    """
    dt = 0.1
    p0 = x[0, 0:3] + ALTITUDE
    world = FleetWorld(
        p0[None], config=SimConfig(setpoint_hold=SetpointHold.EXTRAPOLATE), gains=gains
    )
    try:
        world.reset_state([0], p0[None], velocities=x[0, 3:6][None])
        if follow:
            states = x.copy()
            states[:, 0:3] += ALTITUDE
            world.set_trajectory(0, ZohTrajectory(world.time_s, dt, states))
        worst = 0.0
        for k in range(len(u)):
            if not follow:
                world.set_setpoints((x[k, 0:3] + ALTITUDE)[None], x[k, 3:6][None], u[k][None])
            for j in range(1, substeps + 1):
                world.step(dt / substeps)
                s = j * dt / substeps
                ref = x[k, 0:3] + x[k, 3:6] * s + 0.5 * u[k] * s * s + ALTITUDE
                worst = max(worst, float(np.max(np.abs(world.positions[0] - ref))))
        return worst
    finally:
        world.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=10)
    ap.add_argument("--family", default="paper")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--rho", type=float, default=0.05, help="tube radius [m]")
    ap.add_argument("--out", default="runs/bench/bench_tracking.json")
    args = ap.parse_args(argv)
    model = DoubleIntegrator()
    ss = generate(args.family, args.cases, seed=args.seed)
    pipes = {name: make_pipeline(name, model) for name in PIPELINES}
    loops = {"default (2.5 rad/s)": None, "4 rad/s": 4.0, "6 rad/s": 6.0}
    errors: dict[str, dict[str, list[float]]] = {p: {g: [] for g in loops} for p in PIPELINES}
    followed: dict[str, dict[str, list[float]]] = {p: {g: [] for g in loops} for p in PIPELINES}
    steps: dict[str, list[float]] = {p: [] for p in PIPELINES}
    for i in range(args.cases):
        case = ConflictCase(ss.x1[i], ss.x2[i], args.rho, args.rho, 0.1, 0.1)
        for name, pipe in pipes.items():
            r = pipe.resolve(case)
            steps[name].append(float(np.max(np.abs(np.diff(r.u1, axis=0)))))
            for label, wn in loops.items():
                errors[name][label].append(fly(r.x1, r.u1, gains_for(wn)))
                followed[name][label].append(fly(r.x1, r.u1, gains_for(wn), follow=True))
    rows = []
    print(
        f"{'pipeline':20s} {'flown from':>10s} {'largest input step':>18s} | "
        + " | ".join(f"{g:>20s}" for g in loops)
    )
    for name in PIPELINES:
        row = {
            "pipeline": name,
            "largest_input_step_p50": float(np.median(steps[name])),
            "max_tracking_error_m": {
                g: {"p50": float(np.median(v)), "max": float(np.max(v))}
                for g, v in errors[name].items()
            },
            "max_tracking_error_follower_m": {
                g: {"p50": float(np.median(v)), "max": float(np.max(v))}
                for g, v in followed[name].items()
            },
        }
        rows.append(row)
        for how, key in (
            ("setpoints", "max_tracking_error_m"),
            ("follower", "max_tracking_error_follower_m"),
        ):
            err = row[key]
            cells = " | ".join(f"{err[g]['p50']:9.4f} (max {err[g]['max']:.3f})" for g in loops)
            print(f"{name:20s} {how:>10s} {row['largest_input_step_p50']:18.2f} | {cells}")
    res = {
        "benchmark": "tracking",
        "command": "python benchmarks/bench_tracking.py " + " ".join(argv or sys.argv[1:]),
        "machine": platform.platform(),
        "family": args.family,
        "cases": args.cases,
        "rho_m": args.rho,
        "rows": rows,
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
