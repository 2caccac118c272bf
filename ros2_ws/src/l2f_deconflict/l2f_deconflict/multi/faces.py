"""The separation face of every step against every neighbour: proposed pairwise, repaired.

The policy (greedy, or the learned one) proposes faces for each pair as for a two-UAS
conflict; opposite-face switches are bridged (the LP keeps segments between samples);
where the joint LP keeps slack, the faces of the steps that miss are re-picked from the
relative position the LP reached (:func:`repair_faces`).
"""

from __future__ import annotations

import numpy as np

from l2f_core.geometry import bridge_opposite_faces, face_margins, face_normals
from l2f_deconflict.case import ConflictCase
from l2f_deconflict.policies import greedy_decisions

FAR_M = 100.0
"""Distance [m] at which a guard obstacle is put outside its guard steps: its rows then
hold whatever the LP does, so the persistent LP keeps one shape."""


def pair_faces(
    policy,
    mine: np.ndarray,
    theirs: np.ndarray,
    rho_mine: float,
    rho_theirs: float,
    delta: float,
    dt: float,
) -> np.ndarray:
    """(N+1,) faces for ``mine - theirs`` from ``policy`` on the pair's ConflictCase, bridged."""
    case = ConflictCase(mine, theirs, rho_mine, rho_theirs, delta, dt)
    d = np.asarray(policy.decide(case), dtype=np.int64)
    return bridge_opposite_faces(d, case.z, delta)


def guard_obstacle(mine: np.ndarray, theirs: np.ndarray, guard_steps: int, delta: float):
    """A lower-ranked neighbour's guard steps as an LP obstacle: (positions (N+1, 3), faces).

    The first ``guard_steps + 1`` positions are the neighbour's; after them the obstacle
    sits :data:`FAR_M` beyond the face of the last guard step, so only the guard steps
    constrain the LP.
    """
    n_guard = guard_steps + 1
    z = mine[:n_guard, 0:3] - theirs[:n_guard, 0:3]
    d = np.empty(mine.shape[0], dtype=np.int64)
    d[:n_guard] = bridge_opposite_faces(greedy_decisions(z, delta), z, delta)
    d[n_guard:] = d[n_guard - 1]
    pos = np.empty((mine.shape[0], 3))
    pos[:n_guard] = theirs[:n_guard, 0:3]
    # Face d holds for H^d (p' - p_other) <= -delta: p_other = centre + FAR H^d does.
    pos[n_guard:] = mine[n_guard:, 0:3] + FAR_M * face_normals()[d[n_guard:]]
    return pos, d


def missed_steps(
    p: np.ndarray, p_other: np.ndarray, d: np.ndarray, delta: float, tol: float = 1e-6
) -> np.ndarray:
    """(N+1,) bool: steps whose face (or the previous step's, for the segment) ``p`` misses."""
    margins = face_margins(p - p_other, delta)
    k = np.arange(d.shape[0])
    miss = margins[k, d] < -tol
    miss[1:] |= margins[k[1:], d[:-1]] < -tol
    return miss


def repair_faces(p: np.ndarray, p_other: np.ndarray, d: np.ndarray, delta: float) -> np.ndarray:
    """Faces where ``p`` misses re-picked from the reached relative position ``p - p_other``.

    At a missed step the face of largest margin for the position the LP reached is the
    one it comes closest to meeting; the switches this makes are bridged again.
    """
    miss = missed_steps(p, p_other, d, delta)
    if not miss.any():
        return d
    z = p - p_other
    out = d.copy()
    out[miss] = greedy_decisions(z, delta)[miss]
    return bridge_opposite_faces(out, z, delta)
