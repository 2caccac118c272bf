"""Precomputed linear map from Fly-by-logic waypoints to sampled trajectories.

Fly-by-logic's spline (:func:`l2f_deconflict.min_jerk.waypoint_spline`) is linear in the
waypoints and the initial state, and the axes are independent and identical, so for each
axis ``i``::

    p[:, i] = Pw @ w[:, i] + Ps @ s[:, i],   s = [p0, v0, a0] (3, 3)

and likewise for velocity (``Vw``, ``Vs``) and acceleration (``Aw``, ``As``). The matrices
are built once per (dt, waypoint steps) by probing the spline with unit inputs; the
optimiser then works on matrix products only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from l2f_deconflict.min_jerk import waypoint_spline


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
    """

    dt: float
    waypoint_steps: tuple[int, ...]
    Pw: np.ndarray
    Vw: np.ndarray
    Aw: np.ndarray
    Ps: np.ndarray
    Vs: np.ndarray
    As: np.ndarray

    @classmethod
    def build(cls, dt: float, waypoint_steps) -> WaypointSplineMap:
        """Probe the spline with unit inputs; see :func:`waypoint_spline` for arguments."""
        steps = tuple(int(s) for s in waypoint_steps)
        m = len(steps)
        zero = np.zeros(3)

        def probe(p0, v0, a0, w):
            p, v, a = waypoint_spline(p0, v0, a0, w, steps, dt)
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
        return cls(float(dt), steps, pw, vw, aw, ps, vs, as_)

    @property
    def n_steps(self) -> int:
        """Horizon ``N`` [steps]."""
        return self.waypoint_steps[-1]

    @property
    def n_waypoints(self) -> int:
        """Number of waypoints ``M``."""
        return len(self.waypoint_steps)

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
