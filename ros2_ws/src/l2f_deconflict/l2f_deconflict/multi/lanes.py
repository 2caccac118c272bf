"""Altitude lanes inside the tube, by heading: the semicircular rule scaled to a tube.

Crewed aviation keeps crossing traffic apart by cruising altitude chosen from the
magnetic track (the semicircular rule). Here the vertical room a tube leaves,
``2 (rho - tube_margin)``, holds ``L = floor(2 r / spacing) + 1`` levels ``spacing``
apart (``spacing = delta + separation_margin``), and a UAS whose plan heads into sector
``s`` of ``L`` equal horizontal sectors flies level ``s``: two UAS in different sectors
are ``spacing`` apart vertically wherever both are on their levels, so they do not
conflict there, and opposite headings always differ in sector. A plan that is mostly
vertical takes the sector of its id hash. The offset ramps in over the first
``ramp_steps`` of the plan's motion and out over its last, by a min-jerk step, so the
wish starts and ends on the plan.
"""

from __future__ import annotations

import copy

import numpy as np

from l2f_core.min_jerk import rest_to_rest
from l2f_deconflict.multi.priority import id_hash
from l2f_deconflict.protocol.grid import PlanGrid

MOVING_M_S = 1e-3
"""A plan state faster than this (inf-norm) is in motion [m/s]."""


def lane_levels(room: float, spacing: float) -> int:
    """Levels ``spacing`` apart [m] that fit in ``[-room, room]`` [m] (at least 1)."""
    if spacing <= 0.0 or room <= 0.0:
        return 1
    return int(np.floor(2.0 * room / spacing + 1e-9)) + 1


def lane_offset(states: np.ndarray, uas_id: int, room: float, spacing: float) -> float:
    """Vertical offset [m] of the level of a plan ``states`` (K, 6) [m, m/s]; 0: one level."""
    levels = lane_levels(room, spacing)
    if levels < 2:
        return 0.0
    d = states[-1, 0:3] - states[0, 0:3]
    if np.hypot(d[0], d[1]) < abs(d[2]) or not np.any(d[0:2]):
        sector = id_hash(uas_id) % levels
    else:
        heading = np.arctan2(d[1], d[0]) + np.pi  # [0, 2 pi]
        sector = int(np.floor(heading / (2.0 * np.pi) * levels)) % levels
    return (sector - (levels - 1) / 2.0) * spacing


def laned(plan: PlanGrid, offset: float, ramp_steps: int) -> PlanGrid:
    """``plan`` raised by ``offset`` [m] while it moves, ramped in and out (module docstring).

    A plan whose motion is shorter than two ramps is raised over a shorter ramp each way.
    """
    out = copy.copy(plan)
    if offset == 0.0:
        return out
    moving = np.flatnonzero(np.max(np.abs(plan.states[:, 3:6]), axis=1) > MOVING_M_S)
    if moving.size < 2:
        return out
    first, last = int(moving[0]), int(moving[-1])
    n = min(int(ramp_steps), (last - first) // 2)
    if n < 1:
        return out
    p, v = rest_to_rest(np.zeros(3), np.array([0.0, 0.0, offset]), n * plan.dt, plan.dt)
    z = np.zeros(plan.states.shape[0])
    vz = np.zeros_like(z)
    z[first : first + n + 1] = p[:, 2]
    z[first + n + 1 : last - n] = offset
    z[last - n : last + 1] = p[::-1, 2]
    vz[first : first + n + 1] = v[:, 2]
    vz[last - n : last + 1] = -v[::-1, 2]
    out.states = plan.states.copy()
    out.states[:, 2] += z
    out.states[:, 5] += vz
    return out
