"""Hand-built conflicting pairs for the deconfliction-core tests (not a test module).

Straight rest-to-rest min-jerk legs of 4 s at dt = 0.1 s (N = 40) that meet near a
collision point at the horizon midpoint: crossings, head-on and overtaking encounters,
with seeded random offsets so that the conflicts differ.
"""

from __future__ import annotations

import numpy as np

from l2f_core.geometry import in_conflict
from l2f_core.min_jerk import rest_to_rest
from l2f_deconflict.case import ConflictCase
from l2f_deconflict.scenarios import generate

T = 4.0
DT = 0.1


def leg(p0, pf, duration: float = T, dt: float = DT) -> np.ndarray:
    """(N+1, 6) planned states of a rest-to-rest min-jerk leg."""
    p, v = rest_to_rest(np.asarray(p0, float), np.asarray(pf, float), duration, dt)
    return np.hstack([p, v])


def _unit(azimuth: float) -> np.ndarray:
    return np.array([np.cos(azimuth), np.sin(azimuth), 0.0])


def encounter(kind: str, rng: np.random.Generator, length: float = 2.4) -> tuple:
    """Planned states (x1, x2) of one encounter of ``kind`` around a random point."""
    c = np.array([0.0, 0.0, 1.5]) + rng.uniform(-0.5, 0.5, 3)
    a = rng.uniform(0.0, 2.0 * np.pi)
    jitter = rng.uniform(-0.04, 0.04, (4, 3))
    d1 = _unit(a)
    if kind == "crossing":
        d2 = _unit(a + np.deg2rad(rng.uniform(60.0, 120.0)))
        l2 = length
    elif kind == "head_on":
        d2 = _unit(a + np.pi + np.deg2rad(rng.uniform(-8.0, 8.0)))
        l2 = length
    elif kind == "overtaking":
        d2 = _unit(a + np.deg2rad(rng.uniform(-3.0, 3.0)))
        l2 = 0.5 * length
    else:
        raise ValueError(f"unknown kind {kind!r}")
    x1 = leg(c - 0.5 * length * d1 + jitter[0], c + 0.5 * length * d1 + jitter[1])
    x2 = leg(c - 0.5 * l2 * d2 + jitter[2], c + 0.5 * l2 * d2 + jitter[3])
    return x1, x2


def sample_cases(
    seed: int,
    count: int,
    rho: float = 0.06,
    delta: float = 0.1,
    kinds=("crossing", "head_on", "overtaking"),
) -> list[ConflictCase]:
    """``count`` conflicting cases, cycling through ``kinds``, reproducible from ``seed``."""
    rng = np.random.default_rng(seed)
    out: list[ConflictCase] = []
    i = 0
    while len(out) < count:
        x1, x2 = encounter(kinds[i % len(kinds)], rng)
        i += 1
        # Step 0 cannot move: keep conflicts that start later.
        if (
            in_conflict(x1[:, :3], x2[:, :3], delta)
            and np.max(np.abs(x1[0, :3] - x2[0, :3])) > delta
        ):
            out.append(ConflictCase(x1, x2, rho, rho, delta, DT))
    return out


def sampled_cases(per_family: int, rho: float, seed: int) -> list[ConflictCase]:
    """``per_family`` generated conflicts of each of the paper, head-on and crossing
    families (seeds ``seed``, ``seed + 1``, ``seed + 2``), both tubes ``rho`` [m]."""
    out = []
    for i, fam in enumerate(("paper", "head_on", "crossing")):
        s = generate(fam, per_family, seed + i)
        for k in range(s.x1.shape[0]):
            out.append(ConflictCase(s.x1[k], s.x2[k], rho, rho, s.delta, s.dt))
    return out
