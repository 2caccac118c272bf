"""The separation face of every step against every neighbour: proposed pairwise, repaired.

The policy (greedy, or the learned one) proposes faces for each pair as for a two-UAS
conflict; opposite-face switches are bridged (the LP keeps segments between samples);
where the joint LP keeps slack, the faces of the steps that miss are re-picked from the
relative position the LP reached (:func:`repair_faces`).
"""

from __future__ import annotations

import numpy as np

from l2f_core.geometry import bridge_opposite_faces, face_margins
from l2f_deconflict.case import ConflictCase
from l2f_deconflict.policies import greedy_decisions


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
