"""Sampled trajectories as functions of time: position, velocity and acceleration setpoints.

Plans (``MissionPlan`` messages, plan files) hold positions and velocities at
``t0 + k dt``, ``k = 0..N``. :class:`PlanTrajectory` evaluates them at any time: a cubic
Hermite segment between samples (it reproduces positions and velocities at the samples
exactly), accelerations from central differences of the velocities, linear in between.
Before ``t0`` the vehicle holds the first position at rest; after the last sample, the last
position at rest (a finished mission hovers at its end point).

Look-aheads hold the states of the CA-MPC's double integrator; :class:`ZohTrajectory`
evaluates them exactly, joined by the constant input of each step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class PlanTrajectory:
    """Positions and velocities sampled every ``dt`` from ``t0``.

    Attributes
    ----------
    t0 : float
        Time of sample 0 [s].
    dt : float
        Sampling time [s], > 0.
    positions : (N+1, 3) array
        [m, ENU].
    velocities : (N+1, 3) array
        [m/s].
    """

    t0: float
    dt: float
    positions: np.ndarray
    velocities: np.ndarray

    def __post_init__(self) -> None:
        p = np.array(self.positions, dtype=float)
        v = np.array(self.velocities, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 2:
            raise ValueError(f"positions must be (N+1, 3) with N >= 1, got {p.shape}")
        if v.shape != p.shape:
            raise ValueError(
                f"velocities must have the shape of positions {p.shape}, got {v.shape}"
            )
        for name, arr in (("positions", p), ("velocities", v)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} must be finite")
        if not (np.isfinite(self.dt) and self.dt > 0.0):
            raise ValueError(f"dt must be > 0, got {self.dt!r}")
        if not np.isfinite(self.t0):
            raise ValueError(f"t0 must be finite, got {self.t0!r}")
        acc = np.gradient(v, self.dt, axis=0)
        for name, arr in (("positions", p), ("velocities", v), ("_acc", acc)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def n_steps(self) -> int:
        """N (the plan has N+1 samples)."""
        return self.positions.shape[0] - 1

    @property
    def end_time(self) -> float:
        """Time of the last sample [s]."""
        return self.t0 + self.n_steps * self.dt

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position [m], velocity [m/s] and acceleration [m/s^2] setpoints at time ``t`` [s].

        Returns
        -------
        three (3,) arrays.
        """
        s = (float(t) - self.t0) / self.dt
        if s <= 0.0:
            return self.positions[0].copy(), np.zeros(3), np.zeros(3)
        if s >= self.n_steps:
            return self.positions[-1].copy(), np.zeros(3), np.zeros(3)
        k = int(np.floor(s))
        u = s - k
        if u < 1e-9:  # on a sample: exact
            return self.positions[k].copy(), self.velocities[k].copy(), self._acc[k].copy()
        h = self.dt
        p0, p1 = self.positions[k], self.positions[k + 1]
        m0, m1 = h * self.velocities[k], h * self.velocities[k + 1]
        u2, u3 = u * u, u * u * u
        pos = (
            (2 * u3 - 3 * u2 + 1) * p0
            + (u3 - 2 * u2 + u) * m0
            + (-2 * u3 + 3 * u2) * p1
            + (u3 - u2) * m1
        )
        vel = (
            (6 * u2 - 6 * u) * p0
            + (3 * u2 - 4 * u + 1) * m0
            + (-6 * u2 + 6 * u) * p1
            + (3 * u2 - 2 * u) * m1
        ) / h
        acc = (1.0 - u) * self._acc[k] + u * self._acc[k + 1]
        return pos, vel, acc


@dataclass(frozen=True, eq=False)
class ZohTrajectory:
    """A trajectory of the CA-MPC's model: states joined by constant accelerations.

    States come every ``dt`` from ``t0``; step k holds the input ``(v_{k+1} - v_k) / dt``
    (zero-order hold). It is what a UAS' look-ahead holds; a vehicle that follows it (an
    onboard follower fed the look-ahead, :meth:`l2f_sim.world.FleetWorld.set_trajectory`)
    evaluates it at every control tick. Between samples the position is the exact
    parabola of the held input. Before ``t0`` the trajectory is at its first state (as
    at ``t0``); after its last sample, at rest at its last position.

    Attributes
    ----------
    t0 : float
        Time of state 0 [s].
    dt : float
        Step [s], > 0.
    states : (M+1, 6) array
        Positions [m, ENU] and velocities [m/s], M >= 1.
    """

    t0: float
    dt: float
    states: np.ndarray

    def __post_init__(self) -> None:
        x = np.array(self.states, dtype=float)
        if x.ndim != 2 or x.shape[1] != 6 or x.shape[0] < 2:
            raise ValueError(f"states must be (M+1, 6) with M >= 1, got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError("states must be finite")
        if not (np.isfinite(self.dt) and self.dt > 0.0):
            raise ValueError(f"dt must be > 0, got {self.dt!r}")
        if not np.isfinite(self.t0):
            raise ValueError(f"t0 must be finite, got {self.t0!r}")
        x.setflags(write=False)
        object.__setattr__(self, "states", x)
        inputs = np.diff(x[:, 3:6], axis=0) / self.dt
        inputs.setflags(write=False)
        object.__setattr__(self, "_inputs", inputs)

    @property
    def end_time(self) -> float:
        """Time of the last state [s]."""
        return self.t0 + (self.states.shape[0] - 1) * self.dt

    def _step(self, t: float) -> tuple[int, float]:
        """(k, tau): the step ``t`` falls in and the time into it; k = M past the end."""
        m = self.states.shape[0] - 1
        s = (float(t) - self.t0) / self.dt
        k = int(np.floor(s + 1e-9))  # a time on a sample belongs to the step it starts
        if k < 0:
            return 0, 0.0
        if k >= m:
            return m, 0.0
        return k, max(float(t) - self.t0 - k * self.dt, 0.0)

    def acceleration(self, t: float) -> np.ndarray:
        """The input held at ``t`` [m/s^2] (:meth:`sample`'s acceleration)."""
        k, _ = self._step(t)
        return self._inputs[k].copy() if k < self._inputs.shape[0] else np.zeros(3)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position [m], velocity [m/s] and acceleration [m/s^2] at time ``t`` [s]."""
        k, tau = self._step(t)
        x = self.states[k]
        if k >= self._inputs.shape[0]:
            return x[0:3].copy(), np.zeros(3), np.zeros(3)
        u = self._inputs[k]
        return x[0:3] + tau * (x[3:6] + 0.5 * tau * u), x[3:6] + tau * u, u.copy()
