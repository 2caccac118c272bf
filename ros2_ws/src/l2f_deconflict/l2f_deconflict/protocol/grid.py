"""The common time grid ``t_k = k dt``: the mission plan on it, the intended trajectory.

Every UAS steps at the same boundaries, so two look-aheads are compared step by step
without interpolation and the two revisions of an exchange live on the same steps.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline

_EPS_STEPS = 1e-6
"""Tolerance [steps] when mapping a time onto the grid (round-off of ns timestamps)."""
_BLEND_STEPS = 10
"""Longest return from the end of a revision to the plan [steps]."""
MAX_PLAN_STEPS = 1_000_000
"""Most grid steps a plan may span (28 h at dt = 0.1 s, 48 MB of states); an intended
trajectory keeps no more of the past than that either (:meth:`IntendedTrajectory.adopt`)."""


@dataclass(frozen=True)
class Setpoint:
    """Full-state setpoint at one time: position [m], velocity [m/s], acceleration [m/s^2]."""

    t: float
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


def grid_index(t: float, dt: float) -> int:
    """Grid step k with ``k dt <= t`` (round-off of a few ns counts as on the boundary)."""
    return int(np.floor(t / dt + _EPS_STEPS))


def on_grid(t: float, dt: float) -> int | None:
    """Grid index k if ``t = k dt`` (within 1e-6 steps), else None."""
    k = int(round(t / dt))
    return k if abs(t / dt - k) <= _EPS_STEPS else None


class PlanGrid:
    """A mission plan resampled onto the grid ``k dt`` (cubic Hermite), hover outside.

    Parameters
    ----------
    t0, dt : float
        Plan start and step [s].
    states : (K, 6) array
        Planned states [m, m/s], state i at ``t0 + i dt``.
    rho : float
        Tube radius [m] (< 0: mission not met; the tube is then taken as zero width).
    grid_dt : float
        Step of the common grid [s].
    """

    def __init__(self, t0: float, dt: float, states: np.ndarray, rho: float, grid_dt: float):
        states = np.asarray(states, dtype=float)
        if states.ndim != 2 or states.shape[1] != 6 or states.shape[0] < 2:
            raise ValueError(f"plan states must have shape (K>=2, 6), got {states.shape}")
        if not np.all(np.isfinite(states)):
            raise ValueError("plan states hold a non-finite value")
        if not np.isfinite(dt) or dt <= 0.0:
            raise ValueError(f"plan dt must be finite and > 0, got {dt!r}")
        if not np.isfinite(rho):
            raise ValueError(f"plan rho must be finite, got {rho!r}")
        self.rho = max(float(rho), 0.0)
        self.t0 = float(t0)
        self.dt = float(grid_dt)
        t = t0 + dt * np.arange(states.shape[0])
        if not (t[-1] - t[0]) / grid_dt <= MAX_PLAN_STEPS:
            raise ValueError(
                f"plan spans {t[-1] - t[0]:.6g} s: more than {MAX_PLAN_STEPS} steps of {grid_dt} s"
            )
        spline = CubicHermiteSpline(t, states[:, 0:3], states[:, 3:6], axis=0)
        self.k_lo = int(np.ceil(t[0] / grid_dt - _EPS_STEPS))
        k_hi = int(np.floor(t[-1] / grid_dt + _EPS_STEPS))
        tk = np.clip(grid_dt * np.arange(self.k_lo, k_hi + 1), t[0], t[-1])
        self.states = np.hstack([spline(tk), spline(tk, 1)])

    @property
    def k_hi(self) -> int:
        """Last grid index of the plan."""
        return self.k_lo + self.states.shape[0] - 1

    def at_steps(self, ks: np.ndarray) -> np.ndarray:
        """(len(ks), 6) planned states at grid indices ``ks`` (hover before and after)."""
        return _held(self.states, self.k_lo, ks)

    def delayed(self, steps: int) -> PlanGrid:
        """The same plan flown ``steps`` grid steps later (>= 0): same path, same rho."""
        if int(steps) != steps or steps < 0:
            raise ValueError(f"steps must be an int >= 0, got {steps!r}")
        out = copy.copy(self)
        out.k_lo = self.k_lo + int(steps)
        return out


def _held(states: np.ndarray, k0: int, ks: np.ndarray) -> np.ndarray:
    idx = np.asarray(ks, dtype=np.int64) - k0
    out = states[np.clip(idx, 0, states.shape[0] - 1)].copy()
    out[(idx < 0) | (idx >= states.shape[0]), 3:6] = 0.0
    return out


class IntendedTrajectory:
    """The trajectory this UAS means to fly: the plan, overwritten by adopted revisions."""

    def __init__(self, plan: PlanGrid) -> None:
        self.plan = plan
        self._k0 = plan.k_lo
        self._states = plan.states.copy()
        self.revised_until = -(2**62)
        """Last grid index covered by a revision (look-aheads before it are ``REVISED``)."""

    def at_steps(self, ks: np.ndarray) -> np.ndarray:
        """(len(ks), 6) intended states at grid indices ``ks``."""
        return _held(self._states, self._k0, ks)

    def adopt(self, k_a: int, states: np.ndarray, tube_radius: float | None = None) -> None:
        """Fly ``states`` (N+1, 6) at steps ``k_a..k_a+N``, then blend back (see below).

        After the revision's last step the plan resumes through a blend of up to
        ``_BLEND_STEPS`` steps (:func:`return_blend`, within ``tube_radius`` of the plan,
        default its rho), which replaces whatever older revision was there: a jump back
        would ask the vehicle for a step of up to a tube radius, which it tracks with an
        overshoot.
        """
        n1 = states.shape[0]
        end = k_a + n1 - 1
        ks_after = np.arange(end + 1, end + 1 + _BLEND_STEPS)
        after = self.plan.at_steps(ks_after)
        limit = self.plan.rho if tube_radius is None else tube_radius
        blend = return_blend(
            states[-1], self.plan.at_steps(np.r_[end, ks_after]), self.plan.dt, limit
        )
        after[: blend.shape[0]] = blend
        lo = self._first_kept(k_a)
        hi = max(self._k0 + self._states.shape[0] - 1, ks_after[-1])
        if lo != self._k0 or hi > self._k0 + self._states.shape[0] - 1:
            self._states = self.at_steps(np.arange(lo, hi + 1))
            self._k0 = lo
        self._states[k_a - self._k0 : end + 1 - self._k0] = states
        self._states[end + 1 - self._k0 : ks_after[-1] + 1 - self._k0] = after
        self.revised_until = max(self.revised_until, end + blend.shape[0])

    def _first_kept(self, k_a: int) -> int:
        """First grid index held once states from ``k_a`` are written."""
        lo = min(self._k0, k_a)
        if k_a - lo > MAX_PLAN_STEPS:
            # What is held began long before k_a (a plan flown, or stamped on another
            # clock, long ago): the past before the step ahead of k_a is let go. Kept, it
            # would be every step from there on: 1.8e10 for a plan at t = 0 on the wall clock.
            lo = k_a - 1
        return lo

    def commit(self, k_a: int, states: np.ndarray) -> None:
        """Fly ``states`` (N+1, 6) at steps ``k_a..k_a+N``, then hold the last position.

        What lay after ``k_a`` is dropped: past step ``k_a + N`` the UAS hovers where the
        states end (at rest, for the multi-UAS method's look-aheads).
        """
        end = k_a + states.shape[0] - 1
        lo = self._first_kept(k_a)
        self._states = self.at_steps(np.arange(lo, end + 1))
        self._k0 = lo
        self._states[k_a - lo :] = states
        self.revised_until = end

    def setpoint(self, t: float) -> Setpoint:
        """Exact ZOH evaluation between the grid steps around ``t``."""
        dt = self.plan.dt
        k = grid_index(t, dt)
        x0, x1 = self.at_steps(np.array([k, k + 1]))
        return zoh_setpoint(t, x0, x1, t - k * dt, dt)


def zoh_setpoint(t: float, x0: np.ndarray, x1: np.ndarray, tau: float, dt: float) -> Setpoint:
    """The setpoint ``tau`` [s] into the ZOH step from state ``x0`` to ``x1`` ((6,) each).

    The step's input is ``(v1 - v0) / dt``; ``tau`` is clipped to ``[0, dt]``.
    """
    tau = min(max(tau, 0.0), dt)
    u = (x1[3:6] - x0[3:6]) / dt
    p = x0[0:3] + x0[3:6] * tau + 0.5 * u * tau**2
    return Setpoint(t, p, x0[3:6] + u * tau, u)


def return_blend(last: np.ndarray, base: np.ndarray, dt: float, limit: float = 0.0) -> np.ndarray:
    """States that take a revision's ``last`` state (6,) back onto ``base`` (M+1, 6).

    ``base`` holds the trajectory to return to at the revision's last step and the M
    steps after it. The offset ``last - base[0]`` (position and velocity) decays to zero
    along a cubic Hermite curve over T steps, the longest T <= M along which the offset
    stays within ``max(|last_p - base_p|_inf, limit)`` [m]: the blend strays from the
    trajectory it returns to (the plan) no farther than the tube ``limit`` or the
    revision itself. Returns the (T-1, 6) states strictly between (empty: the plain
    jump, when even a short blend would stray).

    The tube comes first: a revision that ends moving fast away from the plan gets a
    short blend, whose accelerations can exceed the vehicle's (one such blend of the
    4-UAS case study asks 16.9 m/s^2 and is tracked 0.46 m off, the mission still met).
    """
    dp = last[0:3] - base[0, 0:3]
    dv = last[3:6] - base[0, 3:6]
    bound = max(float(np.max(np.abs(dp))), float(limit)) + 1e-9
    for t_steps in range(base.shape[0] - 1, 1, -1):
        off_p, off_v = hermite_decay(t_steps, dt, dp, dv)
        if np.max(np.abs(off_p)) > bound:
            continue
        return base[1:t_steps] + np.hstack([off_p, off_v])
    return np.empty((0, 6))


def hermite_decay(t_steps: int, dt: float, dp, dv) -> tuple[np.ndarray, np.ndarray]:
    """An offset taken to zero at rest along a cubic Hermite curve over ``t_steps`` steps.

    ``dp`` [m] and ``dv`` [m/s] are the offset and its rate at step 0, ``(..., 3)``.
    Returns the position and velocity offsets at steps ``1 .. t_steps - 1``, each
    ``(..., t_steps - 1, 3)``.
    """
    span = t_steps * dt
    s = np.arange(1, t_steps) / t_steps
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    d00, d10 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1
    dp = np.asarray(dp, dtype=float)[..., None, :]
    dv = np.asarray(dv, dtype=float)[..., None, :]
    off_p = h00[:, None] * dp + (h10 * span)[:, None] * dv
    off_v = (d00 / span)[:, None] * dp + d10[:, None] * dv
    return off_p, off_v
