"""A peer gone silent, kept as a non-cooperative obstacle: where its vehicle may be.

When a peer's look-ahead expires its stack has stopped sending, but its vehicle may
still fly. A vehicle whose stack stops does one of two things: it flies out the
look-ahead last committed (every look-ahead of the multi method ends at rest), or it
holds the last setpoint it was sent, a point of that look-ahead. Either way it ends
somewhere on the path of its last look-ahead and stays there, so that whole path is
the obstacle, for as long as the peer is silent, and it is never expected to move
out of the way. The path is sampled densely enough that keeping ``limit`` from every
sample keeps ``limit - spacing / 2`` from every point of it.
"""

from __future__ import annotations

import numpy as np

from l2f_deconflict.multi.check import Obstacles
from l2f_deconflict.protocol.messages import LookAheadData


def path_points(states: np.ndarray, spacing: float) -> np.ndarray:
    """(M, 3) points along the polyline of ``states[:, 0:3]``, at most ``spacing`` apart [m].

    In inf-norm; the samples themselves are among the points, repeated ones (a hover)
    once.
    """
    if not np.isfinite(spacing) or spacing <= 0.0:
        raise ValueError(f"spacing must be finite and > 0, got {spacing!r}")
    p = np.asarray(states, dtype=float)[:, 0:3]
    out = [p[:1]]
    for a, b in zip(p[:-1], p[1:], strict=True):
        n = int(np.ceil(float(np.max(np.abs(b - a))) / spacing))
        if n > 0:
            out.append(a + np.outer(np.arange(1, n + 1) / n, b - a))
    return np.concatenate(out)


def silent_obstacles(
    lookaheads: dict[int, LookAheadData], length: int, spacing: float
) -> Obstacles:
    """The silent peers' paths as static obstacles over a window of ``length`` steps.

    ``lookaheads``: uas_id -> the last look-ahead held of each silent peer. Each point of
    :func:`path_points` is one obstacle, at rest over the window, under its peer's id.
    """
    ids, points = [], []
    for uid, la in sorted(lookaheads.items()):
        pts = path_points(la.states, spacing)
        ids.append(np.full(len(pts), uid, dtype=np.int64))
        points.append(pts)
    if not points:
        return Obstacles(np.zeros(0, dtype=np.int64), np.zeros((0, length, 6)))
    pts = np.concatenate(points)
    states = np.zeros((len(pts), length, 6))
    states[:, :, 0:3] = pts[:, None, :]
    return Obstacles(np.concatenate(ids), states)
