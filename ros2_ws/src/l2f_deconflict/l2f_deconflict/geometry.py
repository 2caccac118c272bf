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


class SeparationFaces:
    """General polyhedral separation faces ``H^i z <= g^i`` (footnote of Definition 1).

    The conflict region is the polytope ``{z : H~ z <= g~}`` with ``H = -H~``, ``g = -g~``;
    satisfying any one face ``i`` (``H^i z <= g^i``) puts ``z`` outside it. The default
    cube of half-width delta is :meth:`cube`; its rows are in :class:`Face` order.

    Parameters
    ----------
    normals : (m, 3) array
        Rows ``H^i``, each non-zero.
    offsets : (m,) array
        Offsets ``g^i`` [m].
    """

    __slots__ = ("_normals", "_offsets")

    def __init__(self, normals, offsets) -> None:
        h = np.array(normals, dtype=float)
        g = np.array(offsets, dtype=float)
        if h.ndim != 2 or h.shape[1] != 3 or h.shape[0] < 1:
            raise ValueError(f"normals must have shape (m, 3) with m >= 1, got {h.shape}")
        if g.shape != (h.shape[0],):
            raise ValueError(f"offsets must have shape ({h.shape[0]},), got {g.shape}")
        if not (np.all(np.isfinite(h)) and np.all(np.isfinite(g))):
            raise ValueError("normals and offsets must be finite")
        if np.any(np.max(np.abs(h), axis=1) == 0.0):
            raise ValueError("normals holds an all-zero row")
        h.setflags(write=False)
        g.setflags(write=False)
        self._normals = h
        self._offsets = g

    @classmethod
    def cube(cls, delta: float) -> SeparationFaces:
        """The six faces of the inf-norm cube of half-width ``delta`` [m], Face order."""
        return cls(face_normals(), face_offsets(delta))

    @property
    def normals(self) -> np.ndarray:
        """(m, 3) rows ``H^i``."""
        return self._normals

    @property
    def offsets(self) -> np.ndarray:
        """(m,) offsets ``g^i`` [m]."""
        return self._offsets

    @property
    def count(self) -> int:
        """Number of faces m."""
        return self._normals.shape[0]

    def margins(self, z: np.ndarray) -> np.ndarray:
        """(..., m) margins ``g^i - H^i z`` [m] of z (..., 3); >= 0 where face i holds."""
        return self._offsets - np.asarray(z, dtype=float) @ self._normals.T

    def box_extremes(self, z_lo: np.ndarray, z_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Min and max of ``H^i z`` over the axis-aligned box ``z_lo <= z <= z_hi``.

        Parameters
        ----------
        z_lo, z_hi : (..., 3) arrays
            Box corners [m].

        Returns
        -------
        (lo, hi) : (..., m) arrays, ``min/max_{z in box} H^i z`` [m].
        """
        c = 0.5 * (np.asarray(z_lo, dtype=float) + np.asarray(z_hi, dtype=float))
        r = 0.5 * (np.asarray(z_hi, dtype=float) - np.asarray(z_lo, dtype=float))
        mid = c @ self._normals.T
        spread = r @ np.abs(self._normals).T
        return mid - spread, mid + spread


def face_margins(z: np.ndarray, delta: float) -> np.ndarray:
    """(..., 6) margins ``g^i - H^i z`` [m] of the cube faces for z (..., 3), Face order."""
    return face_offsets(delta) - np.asarray(z, dtype=float) @ _H.T
