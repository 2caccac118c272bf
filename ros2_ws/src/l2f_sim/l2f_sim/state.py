"""Fleet state and collision event records returned by :class:`l2f_sim.world.FleetWorld`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class FleetState:
    """Snapshot of all vehicles at one simulated instant (arrays are read-only copies)."""

    time_s: float
    """Simulated time [s]."""
    positions: np.ndarray
    """(N, 3) centre-of-mass positions [m, ENU world frame]."""
    velocities: np.ndarray
    """(N, 3) linear velocities [m/s, world frame]."""
    quaternions_xyzw: np.ndarray
    """(N, 4) attitude quaternions, body (FLU) to world, scalar last."""
    body_rates: np.ndarray
    """(N, 3) angular velocities [rad/s, body frame]."""
    motor_rpm: np.ndarray
    """(N, 4) motor speeds applied during the last physics step [rpm]."""

    def __post_init__(self) -> None:
        for name in ("positions", "velocities", "quaternions_xyzw", "body_rates", "motor_rpm"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))


@dataclass(frozen=True)
class CollisionEvent:
    """Onset of a physical contact between two vehicles' collision bodies."""

    time_s: float
    """Simulated time at the end of the physics step that produced the contact [s]."""
    vehicle_a: int
    """Id of the first vehicle (the smaller index of the pair)."""
    vehicle_b: int
    """Id of the second vehicle."""
    index_a: int
    """Index of the first vehicle in the world's arrays."""
    index_b: int
    """Index of the second vehicle in the world's arrays."""
    position_a: np.ndarray
    """(3,) position of vehicle a at that time [m, ENU]."""
    position_b: np.ndarray
    """(3,) position of vehicle b at that time [m, ENU]."""
    contact_point: np.ndarray
    """(3,) deepest contact point, on vehicle a's body [m, ENU]."""
    penetration: float
    """Penetration depth of the deepest contact point [m] (>= 0)."""

    def __post_init__(self) -> None:
        for name in ("position_a", "position_b", "contact_point"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
