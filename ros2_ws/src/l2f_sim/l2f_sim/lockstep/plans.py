"""Plans of the lockstep harness: evaluation at any time, goals, and plan files (no ROS).

A plan is a :class:`l2f_deconflict.protocol.fleet_sim.PlanSpec` (states ``[p, v]`` sampled
at ``dt`` from ``t0``). Between samples it is the cubic Hermite curve through the sampled
positions and velocities (continuous position and velocity, what a vehicle can track);
before ``t0`` the UAS hovers at its first point and after its last sample at its goal.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from l2f_deconflict.protocol.fleet_sim import PlanSpec

DEFAULT_DELTA = 0.1
"""Minimum separation of a plan file without a ``delta`` key [m, inf-norm]."""


def plan_end(spec: PlanSpec) -> float:
    """Time of the plan's last sample [s]."""
    return spec.t0 + spec.dt * (len(spec.states) - 1)


def goal(spec: PlanSpec) -> np.ndarray:
    """The plan's last position (3,) [m]."""
    return np.asarray(spec.states[-1, 0:3], dtype=float)


def plan_state(spec: PlanSpec, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(positions, velocities, accelerations) of the plan at times ``t`` [s], each (M, 3)."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    x = np.asarray(spec.states, dtype=float)
    last = len(x) - 1
    u = np.clip((t - spec.t0) / spec.dt, 0.0, last)
    k = np.minimum(np.floor(u).astype(int), max(last - 1, 0))
    if last == 0:
        z = np.zeros((len(t), 3))
        return np.repeat(x[:1, 0:3], len(t), axis=0), z, z
    s = (u - k)[:, None]
    h = spec.dt
    p0, v0, p1, v1 = x[k, 0:3], x[k, 3:6], x[k + 1, 0:3], x[k + 1, 3:6]
    pos = (
        (2 * s**3 - 3 * s**2 + 1) * p0
        + (s**3 - 2 * s**2 + s) * h * v0
        + (-2 * s**3 + 3 * s**2) * p1
        + (s**3 - s**2) * h * v1
    )
    vel = (
        (6 * s**2 - 6 * s) * p0 / h
        + (3 * s**2 - 4 * s + 1) * v0
        + (-6 * s**2 + 6 * s) * p1 / h
        + (3 * s**2 - 2 * s) * v1
    )
    acc = (
        (12 * s - 6) * p0 / h**2
        + (6 * s - 4) * v0 / h
        + (-12 * s + 6) * p1 / h**2
        + (6 * s - 2) * v1 / h
    )
    outside = ((t < spec.t0) | (t > plan_end(spec)))[:, None]
    return pos, np.where(outside, 0.0, vel), np.where(outside, 0.0, acc)


def plan_point(spec: PlanSpec, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(position, velocity, acceleration), (3,) each, of the plan at one time ``t`` [s].

    :func:`plan_state` at a scalar without its array overhead (asked 50 times a second).
    """
    x = spec.states
    last = len(x) - 1
    u = (float(t) - spec.t0) / spec.dt
    if u < 0.0 or last == 0:
        return x[0, 0:3].astype(float), np.zeros(3), np.zeros(3)
    if u > last:
        return x[last, 0:3].astype(float), np.zeros(3), np.zeros(3)
    k = min(int(u), last - 1)
    s = u - k
    h = spec.dt
    p0, v0, p1, v1 = x[k, 0:3], x[k, 3:6], x[k + 1, 0:3], x[k + 1, 3:6]
    s2, s3 = s * s, s * s * s
    pos = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * h * v0
    pos = pos + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * h * v1
    vel = (6 * s2 - 6 * s) / h * (p0 - p1) + (3 * s2 - 4 * s + 1) * v0 + (3 * s2 - 2 * s) * v1
    acc = (12 * s - 6) / (h * h) * (p0 - p1) + (6 * s - 4) / h * v0 + (6 * s - 2) / h * v1
    return pos, vel, acc


def plans_duration(plans: Mapping[int, PlanSpec]) -> float:
    """Time of the last plan's end, from the run's start at t = 0 [s]."""
    return max(plan_end(s) for s in plans.values())


def read_plan_file(path) -> tuple[dict[int, PlanSpec], float]:
    """(plans, delta [m]) of a plan file (plan-and-run-files.md; ``delta`` optional).

    The file's ``rho`` is each tube's radius and priority is the UAS id. Plans start at
    t = 0 of the run. Raises ``ValueError`` naming the file and key at fault.
    """
    from l2f_planner.plan_file import read_plan  # the planner's contract, checked there

    p = Path(path)
    if not p.is_file():
        raise ValueError(f"scenario: plan file {str(p)!r} does not exist")
    try:
        plan = read_plan(p)
    except (OSError, ValueError) as exc:
        raise ValueError(f"scenario: {str(p)!r}: {exc}") from None
    delta = DEFAULT_DELTA
    if "delta" in plan.extra:
        d = plan.extra["delta"]
        if d.shape != () or d.dtype.kind not in "fiu" or not np.isfinite(d) or float(d) <= 0:
            raise ValueError(f"scenario: {str(p)!r}: delta must be a scalar > 0, got {d!r}")
        delta = float(d)
    if not (np.isfinite(plan.dt) and plan.dt > 0):
        raise ValueError(f"scenario: {str(p)!r}: dt must be > 0, got {plan.dt}")
    for key in ("positions", "velocities", "rho"):
        if not np.all(np.isfinite(getattr(plan, key))):
            raise ValueError(f"scenario: {str(p)!r}: {key} must be finite")
    if len(set(plan.uas_ids.tolist())) != len(plan.uas_ids):
        raise ValueError(f"scenario: {str(p)!r}: uas_ids must be unique, got {plan.uas_ids}")
    plans = {}
    for j, uid in enumerate(plan.uas_ids.tolist()):
        states = np.hstack([plan.positions[j], plan.velocities[j]])
        plans[int(uid)] = PlanSpec(0.0, plan.dt, states, float(plan.rho[j]), int(uid))
    return plans, delta
