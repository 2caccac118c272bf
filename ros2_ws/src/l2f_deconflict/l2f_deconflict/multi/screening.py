"""Which neighbours a UAS must consider this cycle: reach screening and nearness, vectorised.

All neighbours' windows are stacked into one (P, N+1, 6) array, so a cycle costs a few
numpy operations whatever the fleet size; only the neighbours in reach go further.
"""

from __future__ import annotations

import numpy as np


def in_reach(mine: np.ndarray, theirs: np.ndarray, reach: float) -> np.ndarray:
    """(P,) bool: neighbours whose first-step inf-norm distance to ``mine`` is below ``reach``.

    Parameters
    ----------
    mine : (N+1, >=3) array
        This UAS' window [m].
    theirs : (P, N+1, >=3) array
        The neighbours' windows on the same steps [m].
    reach : float
        Screening distance [m] (:attr:`MultiConfig.reach`).
    """
    if theirs.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    gap0 = np.max(np.abs(theirs[:, 0, 0:3] - mine[None, 0, 0:3]), axis=1)
    return gap0 < float(reach)


def in_reach_loop(mine: np.ndarray, theirs: np.ndarray, reach: float) -> np.ndarray:
    """:func:`in_reach` one neighbour at a time (the reference the tests compare with)."""
    out = np.zeros(theirs.shape[0], dtype=bool)
    for i in range(theirs.shape[0]):
        out[i] = float(np.max(np.abs(theirs[i, 0, 0:3] - mine[0, 0:3]))) < float(reach)
    return out


def window_gaps(mine: np.ndarray, theirs: np.ndarray) -> np.ndarray:
    """(P,) smallest inf-norm distance over the window's samples to each neighbour [m]."""
    if theirs.shape[0] == 0:
        return np.zeros(0)
    return np.max(np.abs(theirs[:, :, 0:3] - mine[None, :, 0:3]), axis=2).min(axis=1)


def nearest(gaps: np.ndarray, k: int) -> np.ndarray:
    """Indices of the ``k`` smallest ``gaps`` in increasing order (ties: lower index)."""
    order = np.argsort(gaps, kind="stable")
    return order[: max(int(k), 0)]
