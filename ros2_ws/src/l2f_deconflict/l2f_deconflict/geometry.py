"""Separation geometry: the six faces of the separation cube and Definition 1 conflicts.

``z_k = p1_k - p2_k`` is the difference of positions [m]. The cube ``B_delta`` is
``{z : |z|_inf <= delta}``; choosing a face ``i`` at step ``k`` imposes the convex
half-space ``H^i z_k <= g^i`` that lies outside the cube (eq. pickaside of the paper,
written non-strictly as in an LP).
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class Face(IntEnum):
    """Face of the separation cube chosen at one step; value = row of :func:`face_normals`.

    ``X_POS`` means UAS 1 is at least delta east of UAS 2 (``z_x >= delta``),
    ``X_NEG`` at least delta west, and so on for y (north) and z (up).
    The paper numbers the faces 1..6: ``paper_index = value + 1``.
    """

    X_POS = 0
    X_NEG = 1
    Y_POS = 2
    Y_NEG = 3
    Z_POS = 4
    Z_NEG = 5

    @property
    def paper_index(self) -> int:
        """The face's number 1..6 in the paper's notation."""
        return int(self) + 1


NUM_FACES = len(Face)

_H = np.array(
    [
        [-1.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, -1.0],
        [0.0, 0.0, 1.0],
    ]
)
_H.setflags(write=False)


def face_normals() -> np.ndarray:
    """(6, 3) rows ``H^i``: face ``i`` is satisfied when ``H^i z <= g^i``."""
    return _H


def face_offsets(delta: float) -> np.ndarray:
    """(6,) offsets ``g^i = -delta`` [m] of the six faces."""
    if not np.isfinite(delta) or delta <= 0.0:
        raise ValueError(f"delta must be finite and > 0, got {delta!r}")
    return np.full(NUM_FACES, -float(delta))


def separation_inf(p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    """Per-step inf-norm distance ``|p1_k - p2_k|_inf`` [m]; inputs (..., N+1, 3)."""
    return np.max(np.abs(np.asarray(p1) - np.asarray(p2)), axis=-1)


def conflict_steps(p1: np.ndarray, p2: np.ndarray, delta: float) -> np.ndarray:
    """Boolean (..., N+1): steps in conflict, ``|p1_k - p2_k|_inf < delta`` (Definition 1)."""
    return separation_inf(p1, p2) < delta


def in_conflict(p1: np.ndarray, p2: np.ndarray, delta: float) -> bool | np.ndarray:
    """True where some step of the look-ahead is in conflict (Definition 1)."""
    return np.any(conflict_steps(p1, p2, delta), axis=-1)
