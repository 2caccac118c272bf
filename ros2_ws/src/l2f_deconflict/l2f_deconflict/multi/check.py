"""The check before adoption: a trajectory against every committed look-ahead it must clear.

Every neighbour in reach is checked over the whole window, between the samples too,
along the ZOH trajectories (:func:`l2f_core.geometry.first_continuous_conflicts`). Past
the window both sides hover where their look-aheads end, so a window that is clear
stays clear.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from l2f_core.geometry import first_continuous_conflicts

_SUBSTEPS = 20
"""Evaluation points per step between the samples."""


@dataclass(frozen=True)
class Obstacles:
    """What a trajectory must keep ``limit`` from.

    Attributes
    ----------
    ids : (P,) int array
        Neighbour ids.
    states : (P, N+1, 6) array
        Their windows [m, m/s].
    """

    ids: np.ndarray
    states: np.ndarray

    @property
    def count(self) -> int:
        """Number of neighbours."""
        return int(self.ids.shape[0])

    def subset(self, keep: np.ndarray) -> Obstacles:
        """The neighbours where the (P,) bool ``keep`` is True."""
        return Obstacles(self.ids[keep], self.states[keep])


def conflicts(candidate: np.ndarray, obstacles: Obstacles, limit: float, dt: float) -> np.ndarray:
    """(P,) first step at which ``candidate`` (N+1, 6) comes closer than ``limit`` (-1: never)."""
    if obstacles.count == 0:
        return np.zeros(0, dtype=np.int64)
    first, _ = first_continuous_conflicts(candidate, obstacles.states, dt, limit, _SUBSTEPS)
    return first


def clear(candidate: np.ndarray, obstacles: Obstacles, limit: float, dt: float) -> bool:
    """Whether ``candidate`` keeps ``limit`` from every obstacle over the window."""
    return obstacles.count == 0 or bool(np.all(conflicts(candidate, obstacles, limit, dt) < 0))


def clearance(candidate: np.ndarray, obstacles: Obstacles, dt: float) -> float:
    """Smallest inf-norm distance [m] from ``candidate`` to the obstacles over the window."""
    if obstacles.count == 0:
        return float("inf")
    # A limit beyond any distance makes every pair report its minimum gap.
    _, gap = first_continuous_conflicts(candidate, obstacles.states, dt, 1e9, _SUBSTEPS)
    return float(gap.min())


def within_bounds(states: np.ndarray, u_max: float, v_max: float, dt: float) -> bool:
    """Whether ``states`` (N+1, 6) keep the bounds per axis, to round-off.

    ``|v| <= v_max`` [m/s] and the ZOH inputs ``|dv / dt| <= u_max`` [m/s^2].
    """
    accel = np.abs(np.diff(states[:, 3:6], axis=0)) / dt
    tol = 1e-9
    return bool(
        accel.max() <= u_max * (1 + tol) + tol
        and np.abs(states[:, 3:6]).max() <= v_max * (1 + tol) + tol
    )
