"""The paper's linearised quadrotor at hover, as an exact zero-order-hold double integrator.

State ``x = [px, py, pz, vx, vy, vz]`` [m, m/s, ENU]; input ``u = [ax, ay, az]`` [m/s^2].
Linearised at hover, small roll ``phi`` and pitch ``theta`` and the collective thrust
deviation ``dT`` act as accelerations: ``ax = g * theta``, ``ay = -g * phi``,
``az = dT / m`` (yaw held at zero), so writing the inputs as accelerations loses nothing
and keeps the model identical for every vehicle mass.

Default bounds (Crazyflie 2.x): a thrust-to-weight ratio of 2.25 leaves
``(2.25 - 1) g = 12.3 m/s^2`` of upward acceleration, and a 31 deg tilt limit gives
``g tan(31 deg) = 5.9 m/s^2`` laterally; the box bound uses the smaller figure on every
axis, ``|u_i| <= 5.9 m/s^2``. The velocity bound ``|v_i| <= 2 m/s`` is the usual
indoor Crazyflie envelope (Crazyswarm's high-level commander defaults stay below it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

GRAVITY = 9.81
"""Standard gravity [m/s^2]."""


def _as_axis_bound(value, name: str) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ValueError(f"{name} must be finite and > 0 on every axis, got {value!r}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class DoubleIntegrator:
    """Exact ZOH double integrator ``p+ = p + dt v + dt^2/2 u``, ``v+ = v + dt u``.

    Attributes
    ----------
    dt : float
        Step [s] (0.1 in the paper).
    u_max : (3,) array
        Input bound per axis, ``|u_i| <= u_max_i`` [m/s^2].
    v_max : (3,) array
        Velocity bound per axis, ``|v_i| <= v_max_i`` [m/s].
    """

    dt: float = 0.1
    u_max: np.ndarray = field(default_factory=lambda: np.full(3, 5.9))
    v_max: np.ndarray = field(default_factory=lambda: np.full(3, 2.0))

    def __post_init__(self) -> None:
        if not np.isfinite(self.dt) or self.dt <= 0.0:
            raise ValueError(f"dt must be finite and > 0, got {self.dt!r}")
        object.__setattr__(self, "dt", float(self.dt))
        object.__setattr__(self, "u_max", _as_axis_bound(self.u_max, "u_max"))
        object.__setattr__(self, "v_max", _as_axis_bound(self.v_max, "v_max"))

    @property
    def A(self) -> np.ndarray:
        """(6, 6) state transition matrix."""
        a = np.eye(6)
        a[0:3, 3:6] = self.dt * np.eye(3)
        return a

    @property
    def B(self) -> np.ndarray:
        """(6, 3) input matrix."""
        return np.vstack([0.5 * self.dt**2 * np.eye(3), self.dt * np.eye(3)])

    def simulate(self, x0: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Roll the model out from ``x0``.

        Parameters
        ----------
        x0 : (6,) array
            Initial state [m, m/s].
        u : (N, 3) array, or (..., N, 3) for a batch with x0 of shape (..., 6)
            Accelerations [m/s^2].

        Returns
        -------
        (N+1, 6) array (or (..., N+1, 6)) of states, ``x[0] = x0``.
        """
        x0 = np.asarray(x0, dtype=float)
        u = np.asarray(u, dtype=float)
        if x0.shape[-1] != 6 or u.shape[-1] != 3 or u.shape[:-2] != x0.shape[:-1]:
            raise ValueError(f"simulate: x0 shape {x0.shape} and u shape {u.shape} mismatch")
        dt = self.dt
        v = x0[..., None, 3:6] + dt * np.cumsum(u, axis=-2)
        v = np.concatenate([x0[..., None, 3:6], v], axis=-2)
        dp = dt * v[..., :-1, :] + 0.5 * dt**2 * u
        p = np.concatenate(
            [x0[..., None, 0:3], x0[..., None, 0:3] + np.cumsum(dp, axis=-2)], axis=-2
        )
        return np.concatenate([p, v], axis=-1)

    def plan_inputs(self, x_plan: np.ndarray) -> np.ndarray:
        """Inputs of a UAS that keeps its plan: ``u_k = (v_{k+1} - v_k) / dt``.

        Parameters
        ----------
        x_plan : (N+1, 6) array (or (..., N+1, 6))
            Planned states [m, m/s].

        Returns
        -------
        (N, 3) array (or (..., N, 3)) of accelerations [m/s^2].
        """
        x_plan = np.asarray(x_plan, dtype=float)
        return np.diff(x_plan[..., 3:6], axis=-2) / self.dt

    def replay_plan(self, x_plan: np.ndarray) -> np.ndarray:
        """Re-simulated trajectory of a UAS that keeps its plan (see the scenario spec)."""
        x_plan = np.asarray(x_plan, dtype=float)
        return self.simulate(x_plan[..., 0, :], self.plan_inputs(x_plan))


def plan_peaks(velocities: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Largest velocity and acceleration component of planned trajectories.

    ``velocities``: (..., N+1, 3) [m/s], sampled every ``dt`` [s]; a UAS that keeps its
    plan flies the accelerations ``(v_{k+1} - v_k) / dt``. Returns (speed [m/s],
    acceleration [m/s^2]), each of shape ``...``: what :class:`DoubleIntegrator`'s
    ``v_max`` and ``u_max`` must allow for the plan to be flown as it is.
    """
    v = np.asarray(velocities, dtype=float)
    speed = np.abs(v).max(axis=(-2, -1))
    accel = (np.abs(np.diff(v, axis=-2)) / dt).max(axis=(-2, -1))
    return speed, accel
