"""Plan files as another planner writes them: the six keys of the plan-file contract only.

The project's own plans (``./l2f plan``, the fleet generators) start with a hover, so the
first look-aheads go out before anything moves. A plan file from elsewhere need not:
these start moving at t = 0 or after a jittered hover of up to 0.8 s, fly one rest-to-rest
min-jerk leg each (peak speed 1.5 m/s), and carry no mission, so each flight is scored
against its tube (``rho``). Nothing of the project is imported: numpy alone writes them.

* ``circle_N.npz``: N UAS on a horizontal circle (radius 2 m, or 0.4 m of arc per UAS if
  more) fly to the opposite point; angles jittered by up to 0.05 rad, starts and goals
  by up to 4 cm per axis, the hover before the leg 0.5-0.8 s.
* ``crossing_N.npz``: N UAS from random starts to random goals (at least 0.35 m apart,
  each goal at least 1.5 m from its start horizontally) in a box 1.2 m tall whose
  footprint holds 16 UAS per 9 m^2 (at least 3 m by 3 m), all moving from t = 0.

Usage::

    python benchmarks/foreign_plans.py --out DIR [--sizes 3,12,16,48] [--rho 0.2] [--seed 7]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

DT = 0.1
PEAK_SPEED = 1.5
"""Peak speed of a leg [m/s]: a min-jerk leg of length d and duration T peaks at 1.875 d / T."""


def _leg(start: np.ndarray, goal: np.ndarray, duration: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, duration + 1e-9, DT)
    x = t / duration
    p = start + (goal - start) * (10 * x**3 - 15 * x**4 + 6 * x**5)[:, None]
    v = (goal - start) * ((30 * x**2 - 60 * x**3 + 30 * x**4) / duration)[:, None]
    return p, v


def _duration(length: float) -> float:
    return float(np.ceil(1.875 * length / PEAK_SPEED / DT) * DT)


def _pad(p: np.ndarray, v: np.ndarray, before: int, after: int):
    p = np.vstack([np.tile(p[0], (before, 1)), p, np.tile(p[-1], (after, 1))])
    v = np.vstack([np.zeros((before, 3)), v, np.zeros((after, 3))])
    return p, v


def circle(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    radius = max(2.0, 0.4 * n / (2 * np.pi))
    duration = _duration(2 * radius)
    positions, velocities = [], []
    for i in range(n):
        a = 2 * np.pi * i / n + rng.uniform(-0.05, 0.05)
        on_circle = np.array([radius * np.cos(a), radius * np.sin(a), 0.0])
        start = on_circle + [0, 0, 1.2] + rng.uniform(-0.04, 0.04, 3)
        goal = -on_circle + [0, 0, 1.2] + rng.uniform(-0.04, 0.04, 3)
        hover = int(rng.integers(5, 9))
        p, v = _pad(*_leg(start, goal, duration), hover, 10 - hover)
        positions.append(p)
        velocities.append(v)
    return np.array(positions), np.array(velocities)


def _spread(rng, n: int, low, high, others=None) -> list[np.ndarray]:
    points: list[np.ndarray] = []
    while len(points) < n:
        q = rng.uniform(low, high)
        far = others is None or np.hypot(*(q[:2] - others[len(points)][:2])) > 1.5
        if far and all(np.max(np.abs(q - o)) > 0.35 for o in points):
            points.append(q)
    return points


def crossing(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    half = 1.5 * np.sqrt(max(n, 16) / 16.0)
    low, high = np.array([-half, -half, 0.6]), np.array([half, half, 1.8])
    starts = _spread(rng, n, low, high)
    goals = _spread(rng, n, low, high, others=starts)
    duration = _duration(max(float(np.linalg.norm(g - s)) for s, g in zip(starts, goals)))
    legs = [_pad(*_leg(s, g, duration), 0, 5) for s, g in zip(starts, goals)]
    return np.array([p for p, _ in legs]), np.array([v for _, v in legs])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--sizes", default="3,12,16,48")
    ap.add_argument("--rho", type=float, default=0.2)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args(argv)
    if not np.isfinite(args.rho) or args.rho <= 0:
        ap.error(f"--rho: must be a number > 0, got {args.rho}")
    args.out.mkdir(parents=True, exist_ok=True)
    for n in (int(s) for s in args.sizes.split(",")):
        if n < 2:
            ap.error(f"--sizes: each size must be >= 2, got {n}")
        for name, make in (("circle", circle), ("crossing", crossing)):
            positions, velocities = make(n, np.random.default_rng(args.seed + n))
            path = args.out / f"{name}_{n}.npz"
            np.savez(
                path,
                dt=np.float64(DT),
                uas_ids=np.arange(1, n + 1, dtype=np.int64),
                positions=positions,
                velocities=velocities,
                rho=np.full(n, args.rho),
                plan_time_s=np.zeros(n),
            )
            print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
