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


# --------------------------------------------------------------------- between samples
# Definition 1 and the CA-MPC constrain the samples only. Two UAS closing at 4 m/s move
# 0.4 m apart per 0.1 s step: with face X_NEG at one step and X_POS at the next, the
# samples are >= delta apart while the vehicles pass through each other in between.


def opposite_face(face: int) -> int:
    """The face on the other side of the same axis (X_POS <-> X_NEG, ...)."""
    return int(face) ^ 1


def segment_excursion(u_max, dt: float) -> float:
    """Largest distance [m] between a ZOH segment of the relative position and its chord.

    Between samples the relative position of two double integrators is a parabola with
    acceleration ``u_1 - u_2``, ``|.| <= 2 u_max`` per axis; it leaves the chord by at most
    ``|a| dt^2 / 8``. Separation rows tightened by this and imposed at both ends of a
    segment therefore hold along the whole segment.
    """
    return float(np.max(np.asarray(u_max, dtype=float))) * float(dt) ** 2 / 4.0


def continuous_separation(x1: np.ndarray, x2: np.ndarray, dt: float, substeps: int = 20):
    """``|p1(t) - p2(t)|_inf`` between samples too, for ZOH double-integrator states [m].

    Parameters
    ----------
    x1, x2 : (N+1, 6) arrays
        States ``[p, v]``; the input of step k is ``(v_{k+1} - v_k) / dt`` (exact for
        the ZOH model), so position at ``t_k + s`` is ``p_k + v_k s + a_k s^2 / 2``.
    dt : float
        Step [s].
    substeps : int
        Evaluation points per step (the minimum between them is missed by at most
        ``4 v_rel dt^2 / (8 substeps^2)``-ish; 20 gives well under a millimetre here).

    Returns
    -------
    (N * substeps + 1,) array of separations at ``t_0 + j dt / substeps``.
    """
    a, p, v, dv = _zoh_difference(x1, x2)
    acc = dv / dt
    s = (np.arange(substeps) * (dt / substeps))[None, :, None]
    pos = p[:, None, :] + v[:, None, :] * s + 0.5 * acc[:, None, :] * s * s
    gaps = np.max(np.abs(pos), axis=-1).ravel()
    return np.concatenate([gaps, [np.max(np.abs(a[-1, 0:3]))]])


def chord_minima(z_start: np.ndarray, z_end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact minimum of ``|z_start + s (z_end - z_start)|_inf`` over ``s`` in [0, 1], per row.

    The separation of two sampled trajectories between two samples, where both are taken
    to move in straight lines (a chord); ``z = p1 - p2`` [m].

    Parameters
    ----------
    z_start, z_end : (M, D) arrays
        Differences of positions at the start and the end of M intervals [m].

    Returns
    -------
    (minima [m], s at the minimum in [0, 1]), each (M,).

    Notes
    -----
    The inf-norm along a chord is the upper envelope of the 2D lines ``±(z_i(s))``, a
    convex function of s: its minimum is at an end of the interval or where two of the
    lines cross, so those are the only points evaluated.
    """
    z0 = np.asarray(z_start, dtype=float)
    z1 = np.asarray(z_end, dtype=float)
    if z0.ndim != 2 or z0.shape != z1.shape or z0.shape[1] < 1:
        raise ValueError(
            f"z_start and z_end must be (M, D) arrays of one shape, got {z0.shape}, {z1.shape}"
        )
    if not (np.all(np.isfinite(z0)) and np.all(np.isfinite(z1))):
        raise ValueError("z_start and z_end must be finite")
    slope = z1 - z0
    lines_at_0 = np.concatenate([z0, -z0], axis=1)
    lines_slope = np.concatenate([slope, -slope], axis=1)
    i, j = np.triu_indices(lines_at_0.shape[1], 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        crossings = (lines_at_0[:, j] - lines_at_0[:, i]) / (lines_slope[:, i] - lines_slope[:, j])
    crossings = np.where(np.isfinite(crossings), np.clip(crossings, 0.0, 1.0), 0.0)
    m = z0.shape[0]
    s = np.concatenate([np.zeros((m, 1)), np.ones((m, 1)), crossings], axis=1)
    values = np.abs(z0[:, None, :] + s[..., None] * slope[:, None, :]).max(axis=-1)
    best = np.argmin(values, axis=1)
    rows = np.arange(m)
    return values[rows, best], s[rows, best]


def segment_separation_lower_bound(x1: np.ndarray, x2: np.ndarray, dt: float) -> np.ndarray:
    """(N,) lower bounds [m] of ``|p1(t) - p2(t)|_inf`` over each ZOH step (cheap test).

    On step k the relative position is ``p_k + v_k s + a_k s^2 / 2`` (s in [0, dt],
    ``a_k = (v_{k+1} - v_k) / dt``), so its inf-norm is at least
    ``|p_k| - |v_k| dt - |v_{k+1} - v_k| dt / 2``. Where every bound is >= delta the pair
    is separated along the whole trajectory and :func:`continuous_separation` need not run.
    """
    _, p, v, dv = _zoh_difference(x1, x2)
    return _step_lower_bound(p, v, dv, dt)


def _zoh_difference(x1: np.ndarray, x2: np.ndarray):
    """``a = x1 - x2`` and its per-step ``p_k, v_k, v_{k+1} - v_k`` (shapes checked)."""
    a = np.asarray(x1, dtype=float) - np.asarray(x2, dtype=float)
    if a.ndim != 2 or a.shape[1] < 6 or a.shape[0] < 2:
        raise ValueError(f"x1 - x2 must have shape (N+1, 6), got {a.shape}")
    p, v = a[:-1, 0:3], a[:-1, 3:6]
    return a, p, v, a[1:, 3:6] - v


def _step_lower_bound(p: np.ndarray, v: np.ndarray, dv: np.ndarray, dt: float) -> np.ndarray:
    """:func:`segment_separation_lower_bound` from the parts of :func:`_zoh_difference`.

    ``p, v, dv``: (..., N, 3); the bound is taken over the last axis.
    """
    return (
        np.max(np.abs(p), axis=-1)
        - dt * np.max(np.abs(v), axis=-1)
        - 0.5 * dt * np.max(np.abs(dv), axis=-1)
    )


def _fine_step_minima(p, v, dv, dt: float, substeps: int) -> np.ndarray:
    """(M,) minimum over ``substeps`` points of each step's ``|p + v s + dv s^2 / 2dt|_inf``.

    ``p, v, dv``: (M, 3), the parts of :func:`_zoh_difference` of the steps to evaluate.
    """
    s = (np.arange(substeps) * (dt / substeps))[None, :, None]
    pos = p[:, None, :] + v[:, None, :] * s + (0.5 / dt) * dv[:, None, :] * s * s
    return np.abs(pos).max(axis=-1).min(axis=1)


def first_continuous_conflict(
    x1: np.ndarray, x2: np.ndarray, dt: float, delta: float, substeps: int = 20
) -> tuple[int, float] | None:
    """First step whose ZOH segment comes closer than ``delta``, and the minimum gap [m].

    The same answer as ``continuous_separation(x1, x2, dt, substeps)`` (first index below
    ``delta`` // ``substeps``, minimum), or None where no gap is below ``delta``, at a
    fraction of its cost: only the steps whose
    :func:`segment_separation_lower_bound` is below ``delta`` are evaluated finely (the
    others cannot hold the first conflict nor, when there is one, the minimum). A receiver
    runs this for every peer look-ahead, so a 32-UAS fleet runs it about 5000 times a
    second.
    """
    a, p, v, dv = _zoh_difference(x1, x2)
    bound = _step_lower_bound(p, v, dv, dt)
    end = float(np.abs(a[-1, 0:3]).max())
    near = np.flatnonzero(bound < delta)
    if near.size == 0:
        return None if end >= delta else (a.shape[0] - 1, end)
    step_min = _fine_step_minima(p[near], v[near], dv[near], dt, substeps)
    gap = min(float(step_min.min()), end)
    hit = near[step_min < delta]
    if hit.size:
        return int(hit[0]), gap
    return (a.shape[0] - 1, gap) if end < delta else None


def first_continuous_conflicts(
    x1: np.ndarray, others: np.ndarray, dt: float, delta: float, substeps: int = 20
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`first_continuous_conflict` of ``x1`` against each of several trajectories.

    Parameters
    ----------
    x1 : (N+1, 6) array
        States ``[p, v]`` [m, m/s].
    others : (P, N+1, 6) array
        The trajectories to check ``x1`` against.

    Returns
    -------
    (first, gap) : (P,) int array, (P,) float array
        Per trajectory the first conflict step (-1 where none comes closer than
        ``delta``) and the minimum gap [m] (meaningful where ``first >= 0``), the same
        answers as one :func:`first_continuous_conflict` call each. One pass over all of
        them: a CA-MPC checks its revision against every further peer this way.
    """
    x1 = np.asarray(x1, dtype=float)
    xs = np.asarray(others, dtype=float)
    if x1.ndim != 2 or x1.shape[0] < 2 or x1.shape[1] < 6:
        raise ValueError(f"x1 must have shape (N+1, 6) with N >= 1, got {x1.shape}")
    if xs.ndim != 3 or xs.shape[1:] != x1.shape:
        raise ValueError(
            f"others must have shape (P, N+1, 6) matching x1 {x1.shape}, got {xs.shape}"
        )
    a = x1[None] - xs
    p, v = a[:, :-1, 0:3], a[:, :-1, 3:6]
    dv = a[:, 1:, 3:6] - v
    bound = _step_lower_bound(p, v, dv, dt)
    end = np.abs(a[:, -1, 0:3]).max(axis=1)
    gap = end.copy()
    first = np.where(end < delta, x1.shape[0] - 1, -1)
    who, step = np.nonzero(bound < delta)  # row-major: by trajectory, then step
    if who.size:
        near = (who, step)
        step_min = _fine_step_minima(p[near], v[near], dv[near], dt, substeps)
        np.minimum.at(gap, who, step_min)
        hit = step_min < delta
        hit_who, at = np.unique(who[hit], return_index=True)  # first hit of each
        first[hit_who] = step[hit][at]
    return first, gap


def bridge_opposite_faces(decisions: np.ndarray, z: np.ndarray, delta: float) -> np.ndarray:
    """Decisions without a switch between opposite faces from one step to the next.

    Where ``d_k`` is the opposite of ``d_{k-1}`` (the UAS swap sides on that axis within
    one step), ``d_k`` becomes the perpendicular face of largest planned margin at steps
    ``k`` and ``k+1``: the swap then happens while the UAS are separated on another axis.
    With segment constraints (:attr:`CampcConfig.segment_separation`) such a switch can
    never have zero slack, so this repair is what makes those decisions usable.

    Parameters
    ----------
    decisions : (N+1,) ints
        Faces (:class:`Face` values).
    z : (N+1, 3) array
        Planned difference ``p1 - p2`` [m] (for the margins).
    delta : float
        Minimum separation [m].
    """
    d = np.array(decisions, dtype=np.int64, copy=True)
    margins = face_margins(np.asarray(z, dtype=float)[:, 0:3], delta)
    n = d.shape[0]
    for k in range(1, n):
        if d[k] != opposite_face(d[k - 1]):
            continue
        axis = int(d[k - 1]) // 2
        candidates = [f for f in range(NUM_FACES) if f // 2 != axis]
        ends = margins[k : min(k + 2, n)]
        d[k] = max(candidates, key=lambda f: (float(np.min(ends[:, f])), -f))
    return d
