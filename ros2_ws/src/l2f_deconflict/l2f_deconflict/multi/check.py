"""The check before adoption: a trajectory against every committed look-ahead it must clear.

Higher-ranked neighbours are checked over the whole window, lower-ranked ones over
their guard steps only (:attr:`MultiConfig.yield_guard_steps`); between samples too,
along the ZOH trajectories (:func:`l2f_core.geometry.first_continuous_conflicts`).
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
    steps : (P,) int array
        Steps of each to check, from the window's first: ``N+1`` for a higher-ranked
        neighbour, ``yield_guard_steps + 1`` for a lower-ranked one.
    """

    ids: np.ndarray
    states: np.ndarray
    steps: np.ndarray

    @property
    def count(self) -> int:
        """Number of neighbours."""
        return int(self.ids.shape[0])


def conflicts(candidate: np.ndarray, obstacles: Obstacles, limit: float, dt: float) -> np.ndarray:
    """(P,) first step at which ``candidate`` (N+1, 6) comes closer than ``limit`` (-1: never).

    Each neighbour is checked over its ``steps``; at least two steps are taken so that
    the first segment is checked between its samples.
    """
    out = np.full(obstacles.count, -1, dtype=np.int64)
    for length in np.unique(obstacles.steps):
        rows = np.flatnonzero(obstacles.steps == length)
        n = max(int(length), 2)
        first, _ = first_continuous_conflicts(
            candidate[:n], obstacles.states[rows, :n], dt, limit, _SUBSTEPS
        )
        out[rows] = first
    return out


def clear(candidate: np.ndarray, obstacles: Obstacles, limit: float, dt: float) -> bool:
    """Whether ``candidate`` keeps ``limit`` from every obstacle over its steps."""
    return obstacles.count == 0 or bool(np.all(conflicts(candidate, obstacles, limit, dt) < 0))


def clearance(candidate: np.ndarray, obstacles: Obstacles, dt: float) -> float:
    """Smallest inf-norm distance [m] from ``candidate`` to the obstacles over their steps."""
    if obstacles.count == 0:
        return float("inf")
    # A limit beyond any distance makes every pair report its minimum gap.
    best = float("inf")
    for length in np.unique(obstacles.steps):
        rows = np.flatnonzero(obstacles.steps == length)
        n = max(int(length), 2)
        _, gap = first_continuous_conflicts(
            candidate[:n], obstacles.states[rows, :n], dt, 1e9, _SUBSTEPS
        )
        best = min(best, float(gap.min()))
    return best
