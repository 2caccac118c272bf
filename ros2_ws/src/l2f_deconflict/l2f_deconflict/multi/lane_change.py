"""Lane changes: the other lanes of the tube, tried before any LP.

Where a UAS' wish meets a committed look-ahead, it first tries the other lanes of its
tube: a lattice of constant offsets from the plan, ``spacing`` apart on every axis (the
levels of :mod:`~l2f_deconflict.multi.lanes`, on all three axes: the lattice fills the
inf-norm ball), nearest to where the UAS is first. Each lane is reached from the
committed state by a cubic blend and ends braked to rest, like every look-ahead. The
first that stays in the tube, keeps the bounds and is clear of every obstacle is the
revision, and the UAS stays on that lane. A lane is tried with a few array operations,
where a CA-MPC solve costs milliseconds.
"""

from __future__ import annotations

import itertools

import numpy as np

from l2f_core.model import DoubleIntegrator
from l2f_deconflict.multi.check import Obstacles, clear, within_bounds
from l2f_deconflict.multi.config import MultiConfig
from l2f_deconflict.multi.fallback import stopped
from l2f_deconflict.multi.lanes import lane_levels
from l2f_deconflict.protocol.grid import hermite_decay

EXACT_CHECKS = 8
"""Most lanes per cycle that pass the sampled screen and get the exact check."""
BLEND_STEPS = 10
"""Steps of the blend from the committed state onto a lane (1 s at dt = 0.1 s)."""


def lane_lattice(room: float, spacing: float) -> np.ndarray:
    """(M, 3) lane offsets [m]: ``lane_levels(room, spacing)`` values per axis, centred."""
    n = lane_levels(room, spacing)
    values = (np.arange(n) - (n - 1) / 2.0) * spacing
    return np.array(list(itertools.product(values, repeat=3)), dtype=float)


def nearest_first(offsets: np.ndarray, current: np.ndarray, skip_m: float = 1e-3) -> np.ndarray:
    """Indices of ``offsets`` (M, 3) by distance from ``current`` (3,), ties by index.

    Those within ``skip_m`` (inf-norm) of ``current`` are left out: the UAS is on that
    lane already.
    """
    d = offsets - np.asarray(current, dtype=float)[None, :]
    order = np.lexsort((np.arange(len(offsets)), np.linalg.norm(d, axis=1)))
    return order[np.max(np.abs(d[order]), axis=1) > skip_m]


def lane_windows(
    start: np.ndarray,
    centres: np.ndarray,
    ramp: np.ndarray,
    offsets: np.ndarray,
    dt: float,
    blend_steps: int,
) -> np.ndarray:
    """(M, N+1, 6) windows from ``start`` onto each lane.

    Parameters
    ----------
    start : (6,) array
        The committed state at the window's first step [m, m/s].
    centres : (N+1, 6) array
        The plan on the window (the tube's centres) [m, m/s].
    ramp : (N+1, 2) array
        Share of a lane's offset on the window and its rate [1/s]
        (:func:`~l2f_deconflict.multi.lanes.lane_ramp`).
    offsets : (M, 3) array
        The lanes [m].
    dt : float
        Step [s].
    blend_steps : int
        Steps of the cubic Hermite blend from ``start``'s offset onto the lane.
    """
    lanes = centres[None] + np.concatenate(
        [ramp[None, :, 0:1] * offsets[:, None, :], ramp[None, :, 1:2] * offsets[:, None, :]],
        axis=2,
    )
    out = lanes.copy()
    out[:, 0] = start
    t = min(int(blend_steps), centres.shape[0] - 1)
    if t < 2:
        return out
    off_p, off_v = hermite_decay(
        t, dt, start[0:3] - lanes[:, 0, 0:3], start[3:6] - lanes[:, 0, 3:6]
    )
    out[:, 1:t, 0:3] += off_p
    out[:, 1:t, 3:6] += off_v
    return out


def sampled_clear(
    windows: np.ndarray, obstacles: np.ndarray, limit: float, steps: int
) -> np.ndarray:
    """(M,) whether each window's first ``steps`` samples keep ``limit`` [m] from every obstacle.

    A screen: only the samples, inf-norm; what passes gets the exact check between the
    samples too (:func:`~l2f_deconflict.multi.check.conflicts`).
    """
    if obstacles.shape[0] == 0:
        return np.ones(windows.shape[0], dtype=bool)
    # The inf-norm axis by axis: a reduction over a trailing axis of 3 is the slow part.
    w, o = windows[:, None, :steps], obstacles[None, :, :steps]
    d = np.abs(w[..., 0] - o[..., 0])
    for axis in (1, 2):
        np.maximum(d, np.abs(w[..., axis] - o[..., axis]), out=d)
    return d.min(axis=(1, 2)) >= limit


def change_lane(
    config: MultiConfig,
    model: DoubleIntegrator,
    start: np.ndarray,
    centres: np.ndarray,
    ramp: np.ndarray,
    rho: float,
    obstacles: Obstacles,
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(lane offset (3,) [m], revision, its stopped look-ahead) on another lane, or None.

    ``model`` is the UAS' dynamics (the braking). The lanes of :func:`lane_lattice` in the
    tube ``rho`` [m] around ``centres``, nearest to ``start`` first (:func:`lane_windows`):
    the sampled screen for all, then the exact check of up to :data:`EXACT_CHECKS`; a lane
    is taken when its window stays in the tube, its stopped look-ahead keeps the bounds
    and is clear of every obstacle.
    """
    cfg = config
    offsets = lane_lattice(rho, cfg.resolve_delta)
    order = nearest_first(offsets, start[0:3] - centres[0, 0:3])
    windows = lane_windows(start, centres, ramp, offsets[order], cfg.dt, BLEND_STEPS)
    moving = cfg.horizon - cfg.stop_steps + 1
    # A lane in the tube keeps the limit from an obstacle that keeps it plus rho from
    # the centres: only the others are screened (the exact check covers every one).
    gaps = np.abs(obstacles.states[:, :moving, 0:3] - centres[None, :moving, 0:3]).max(axis=2)
    near = obstacles.states[gaps.min(axis=1) < cfg.resolve_delta + rho]
    screened = np.flatnonzero(sampled_clear(windows, near, cfg.resolve_delta, moving))
    for i in screened[:EXACT_CHECKS]:
        revision = windows[i]
        if float(np.max(np.abs(revision[:, 0:3] - centres[:, 0:3]))) > rho + 1e-9:
            continue
        committed = stopped(model, revision, cfg)
        if within_bounds(committed, cfg.u_max, cfg.v_max, cfg.dt) and clear(
            committed, obstacles, cfg.resolve_delta, cfg.dt
        ):
            return offsets[order[i]], revision, committed
    return None
