"""The vehicles of a lockstep run: the paper's double integrator, or PyBullet Crazyflies.

Both take every UAS' setpoint (position, velocity, acceleration feed-forward) once per
flown sample, from the method's setpoints as a function of time, and advance the fleet by
one sample period:

- :class:`ModelFleet`: a double integrator with the paper's limits
  (``|v_i| <= v_max``, ``|u_i| <= u_max``) tracking the setpoint with a PD law and the
  feed-forward, integrated exactly (zero-order hold).
- :class:`PhysicsFleet`: the Crazyflie 2.x of ``./l2f sim`` (:class:`~l2f_sim.world.FleetWorld`:
  rotor forces, PyBullet at 240 Hz, the cascaded controller at 48 Hz), each vehicle
  handed the setpoint at every sample with its horizontal acceleration taken
  ``lateral_lead_s`` ahead (the attitude loop's lag), as the simulator's onboard
  follower of a look-ahead does (:meth:`~l2f_sim.world.FleetWorld.set_trajectory`).
  What it flies includes the controller's tracking error and attitude dynamics.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np


class Fleet(Protocol):
    """What the lockstep loop needs of its vehicles."""

    def states(self) -> np.ndarray:
        """(N, 6) positions and velocities [m, m/s], in the order of the run's ids."""

    def advance(self, command_at: Callable[[float], list], t: float, h: float) -> None:
        """Track the commands (``command_at(t)``: one per UAS) from ``t`` for ``h`` seconds."""

    def close(self) -> None:
        """Release what the vehicles hold."""


class ModelFleet:
    """The double integrator (module docstring); ``limits``: the HarnessConfig."""

    def __init__(self, positions: np.ndarray, limits) -> None:
        n = positions.shape[0]
        self._x = np.hstack([np.asarray(positions, dtype=float), np.zeros((n, 3))])
        self._limits = limits

    def states(self) -> np.ndarray:
        return self._x.copy()

    def advance(self, command_at: Callable[[float], list], t: float, h: float) -> None:
        cfg = self._limits
        p, v = self._x[:, 0:3], self._x[:, 3:6]
        p_sp, v_sp, a_ff = _command_arrays(command_at(t))
        u = a_ff + cfg.kp * (p_sp - p) + cfg.kd * (v_sp - v)
        u = np.clip(u, -cfg.u_max, cfg.u_max)
        # Keep the velocity at the end of the step within its limit.
        u = np.clip(u, (-cfg.v_max - v) / h, (cfg.v_max - v) / h)
        self._x = np.hstack([p + v * h + 0.5 * u * h * h, v + u * h])

    def close(self) -> None:
        pass


class PhysicsFleet:
    """Crazyflies in one headless PyBullet world (module docstring)."""

    def __init__(self, positions: np.ndarray, ids) -> None:
        from l2f_sim.world import FleetWorld

        self._world = FleetWorld(np.asarray(positions, dtype=float), vehicle_ids=list(ids))

    @staticmethod
    def physics_hz() -> int:
        """The world's physics rate [Hz]: a sample period must be a whole number of steps."""
        from l2f_sim.config import SimConfig

        return SimConfig().physics_hz

    def states(self) -> np.ndarray:
        return np.hstack([self._world.positions, self._world.velocities])

    def advance(self, command_at: Callable[[float], list], t: float, h: float) -> None:
        p_sp, v_sp, a_ff = _command_arrays(command_at(t))
        a_ff[:, 0:2] = _command_arrays(command_at(t + self._world.lateral_lead_s))[2][:, 0:2]
        self._world.set_setpoints(p_sp, v_sp, a_ff)
        self._world.step(h)

    def close(self) -> None:
        self._world.close()


def _command_arrays(commands: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p_sp = np.array([c.position for c in commands], dtype=float)
    v_sp = np.array([c.velocity for c in commands], dtype=float)
    a_ff = np.array([c.acceleration for c in commands], dtype=float)
    return p_sp, v_sp, a_ff
