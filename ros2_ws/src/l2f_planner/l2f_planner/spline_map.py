"""Precomputed linear map from Fly-by-logic waypoints to sampled trajectories.

Fly-by-logic's spline (:func:`l2f_core.min_jerk.waypoint_spline`) is linear in the
waypoints and the initial state, and the axes are independent and identical, so for each
axis ``i``::

    p[:, i] = Pw @ w[:, i] + Ps @ s[:, i],   s = [p0, v0, a0] (3, 3)

and likewise for velocity (``Vw``, ``Vs``) and acceleration (``Aw``, ``As``). The matrices
are built once per (dt, waypoint steps, end condition) by probing the spline with unit
inputs; the optimiser then works on matrix products only.

With ``end_at_rest`` the last segment is instead the fixed-end min-jerk quintic
(:func:`l2f_core.min_jerk.quintic_coefficients`) that arrives at the last waypoint
with zero velocity and acceleration, so a UAS that finishes its plan hovers there
(:func:`rest_end_spline`); the map is still linear in the waypoints and the initial state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from l2f_core.min_jerk import evaluate_quintic, quintic_coefficients, waypoint_spline


def waypoint_steps_for(n_steps: int, period_steps: int) -> tuple[int, ...]:
    """Waypoint steps ``period, 2 period, ..., N`` (the last segment may be shorter).

    Parameters
    ----------
    n_steps : int
        Horizon ``N`` [steps], >= 1.
    period_steps : int
        Steps between waypoints, >= 1.
    """
    if n_steps < 1:
        raise ValueError(f"n_steps must be >= 1, got {n_steps!r}")
    if period_steps < 1:
        raise ValueError(f"period_steps must be >= 1, got {period_steps!r}")
    steps = list(range(period_steps, n_steps, period_steps)) + [n_steps]
    return tuple(steps)


def rest_end_spline(
    p0, v0, a0, waypoints, waypoint_steps, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Waypoint spline whose last segment ends at rest on the last waypoint.

    Segments ``0..M-2`` are :func:`l2f_core.min_jerk.waypoint_spline`'s free-end
    min-jerk segments; segment ``M-1`` is the min-jerk quintic from their end state to
    ``waypoints[-1]`` with end velocity and acceleration zero. Arguments and returns as
    :func:`waypoint_spline` (``p, v, a``: (N+1, 3) [m, m/s, m/s^2]; ``v[N] = a[N] = 0``).
    """
    w = np.asarray(waypoints, dtype=float)
    steps = [int(s) for s in waypoint_steps]
    # waypoint_spline validates dt, shapes and steps (on the full set, so errors match)
    p, v, a = waypoint_spline(p0, v0, a0, w, steps, dt)
    start = steps[-2] if len(steps) > 1 else 0
    zero = np.zeros(3)
    c = quintic_coefficients(
        p[start], v[start], a[start], w[-1], zero, zero, (steps[-1] - start) * dt
    )
    ps, vs, as_ = evaluate_quintic(c, np.arange(1, steps[-1] - start + 1) * dt)
    p[start + 1 :], v[start + 1 :], a[start + 1 :] = ps, vs, as_
    return p, v, a


@dataclass(frozen=True, eq=False)
class WaypointSplineMap:
    """Linear map ``(waypoints, initial state) -> samples`` of the waypoint spline.

    Attributes
    ----------
    dt : float
        Sampling time [s].
    waypoint_steps : tuple of M ints
        Steps of the waypoints; the last is ``N``.
    Pw, Vw, Aw : (N+1, M) arrays
        Weights of the waypoints in position [1], velocity [1/s], acceleration [1/s^2].
    Ps, Vs, As : (N+1, 3) arrays
        Weights of ``(p0, v0, a0)`` in position, velocity, acceleration.
    end_at_rest : bool
        The last segment ends with zero velocity and acceleration (:func:`rest_end_spline`);
        otherwise it is free-end like the others.
    """

    dt: float
    waypoint_steps: tuple[int, ...]
    Pw: np.ndarray
    Vw: np.ndarray
    Aw: np.ndarray
    Ps: np.ndarray
    Vs: np.ndarray
    As: np.ndarray
    end_at_rest: bool = False

    @classmethod
    def build(cls, dt: float, waypoint_steps, end_at_rest: bool = False) -> WaypointSplineMap:
        """Probe the spline with unit inputs.

        ``dt`` and ``waypoint_steps`` as :func:`waypoint_spline`; ``end_at_rest`` picks
        :func:`rest_end_spline` instead.
        """
        steps = tuple(int(s) for s in waypoint_steps)
        m = len(steps)
        zero = np.zeros(3)
        spline = rest_end_spline if end_at_rest else waypoint_spline

        def probe(p0, v0, a0, w):
            p, v, a = spline(p0, v0, a0, w, steps, dt)
            return p[:, 0], v[:, 0], a[:, 0]

        unit = np.eye(m)
        cols_w = [probe(zero, zero, zero, np.outer(unit[j], np.ones(3))) for j in range(m)]
        one, zw = np.ones(3), np.zeros((m, 3))
        cols_s = [
            probe(one, zero, zero, zw),
            probe(zero, one, zero, zw),
            probe(zero, zero, one, zw),
        ]
        arrays = [
            np.column_stack([c[q] for c in cols]) for cols in (cols_w, cols_s) for q in range(3)
        ]
        for arr in arrays:
            arr.setflags(write=False)
        pw, vw, aw, ps, vs, as_ = arrays
        return cls(float(dt), steps, pw, vw, aw, ps, vs, as_, bool(end_at_rest))

    @property
    def n_steps(self) -> int:
        """Horizon ``N`` [steps]."""
        return self.waypoint_steps[-1]

    @property
    def n_waypoints(self) -> int:
        """Number of waypoints ``M``."""
        return len(self.waypoint_steps)

    def fit(self, positions, state0) -> np.ndarray:
        """Waypoints whose sampled positions best match ``positions`` (least squares).

        Parameters
        ----------
        positions : (N+1, 3) array [m]
            Desired positions at steps ``0..N`` (step 0 is fixed by ``state0``).
        state0 : (3, 3) array
            Rows ``p0`` [m], ``v0`` [m/s], ``a0`` [m/s^2].

        Returns
        -------
        (M, 3) array of waypoints [m].
        """
        p = np.asarray(positions, dtype=float)
        s = np.asarray(state0, dtype=float)
        if p.shape != (self.n_steps + 1, 3) or s.shape != (3, 3):
            raise ValueError(
                f"positions must be ({self.n_steps + 1}, 3) and state0 (3, 3), "
                f"got {p.shape} and {s.shape}"
            )
        w, *_ = np.linalg.lstsq(self.Pw[1:], (p - self.Ps @ s)[1:], rcond=None)
        return w

    def sample(self, waypoints, state0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sampled trajectory for waypoints and an initial state.

        Parameters
        ----------
        waypoints : (..., M, 3) array [m]
        state0 : (..., 3, 3) array
            Rows ``p0`` [m], ``v0`` [m/s], ``a0`` [m/s^2].

        Returns
        -------
        p, v, a : (..., N+1, 3) arrays [m, m/s, m/s^2].
        """
        w = np.asarray(waypoints, dtype=float)
        s = np.asarray(state0, dtype=float)
        if w.shape[-2:] != (self.n_waypoints, 3) or s.shape[-2:] != (3, 3):
            raise ValueError(
                f"waypoints must be (..., {self.n_waypoints}, 3) and state0 (..., 3, 3), "
                f"got {w.shape} and {s.shape}"
            )
        return tuple(
            mw @ w + ms @ s
            for mw, ms in ((self.Pw, self.Ps), (self.Vw, self.Vs), (self.Aw, self.As))
        )
