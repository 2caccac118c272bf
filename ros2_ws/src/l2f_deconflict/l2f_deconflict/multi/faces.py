"""The separation face of every step against every neighbour: proposed pairwise, repaired.

The policy (greedy, or the learned one) proposes faces for each pair as for a two-UAS
conflict; opposite-face switches are bridged (the LP keeps segments between samples);
where the joint LP keeps slack, the faces of the steps that miss are re-picked from the
relative position the LP reached (:func:`repair_faces`). Where no revision in the
tube is found from the faces of where the UAS means to fly, the faces are proposed again
from that window shifted ahead of or beside it (:func:`restart_windows`).
"""

from __future__ import annotations

import numpy as np

from l2f_core.geometry import bridge_opposite_faces, face_margins
from l2f_deconflict.case import ConflictCase
from l2f_deconflict.policies import greedy_decisions

RESTARTS = ((1.0, 0.0), (1.0, -1.0), (1.0, 1.0), (0.0, -1.0), (0.0, 1.0), (-1.0, 0.0))
"""(ahead, left) directions of the restarts, in the order tried: ahead, ahead and right,
ahead and left, right, left, behind (unit steps in the heading's frame)."""


def restart_windows(
    x_plan: np.ndarray, window: np.ndarray, count: int, shift_m: float, ramp_steps: int
) -> list[np.ndarray]:
    """``window`` (N+1, 6) shifted along the first ``count`` of :data:`RESTARTS`.

    Directions are in the frame of the plan window's horizontal heading (``x_plan``,
    first to last step; +x when it does not move horizontally); each shift grows
    linearly to ``shift_m`` [m] over ``ramp_steps`` from the start state.
    """
    d = x_plan[-1, 0:2] - x_plan[0, 0:2]
    norm = float(np.hypot(d[0], d[1]))
    fwd = np.array([d[0] / norm, d[1] / norm, 0.0]) if norm > 1e-6 else np.array([1.0, 0, 0])
    left = np.array([-fwd[1], fwd[0], 0.0])
    ramp = np.clip(np.arange(window.shape[0]) / ramp_steps, 0.0, 1.0)
    out = []
    for ahead, side in RESTARTS[:count]:
        shifted = window.copy()
        shifted[:, 0:3] += ramp[:, None] * (shift_m * (ahead * fwd + side * left))[None, :]
        out.append(shifted)
    return out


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
