"""Lanes inside the tube, by heading: a level and a keep-right offset.

Crewed aviation keeps crossing traffic apart by cruising altitude chosen from the track
(the semicircular rule) and passes head-on traffic on the right. Here both are scaled
to the tube. A plan's lane is a constant offset from it, in the plan's own frame:
``forward`` along its displacement, ``right`` horizontal and perpendicular to it, ``up``
completing the frame (the vertical for a level flight).

* **Level** (along ``up``): the room a tube leaves, ``2 (rho - tube_margin)``, holds
  ``L = floor(2 r / spacing) + 1`` levels ``spacing`` apart
  (``spacing = delta + separation_margin``). The horizontal heading falls into one of
  ``L * sectors_per_level`` equal sectors and the UAS flies level
  ``sector mod L``: headings one sector apart, which converge slowly, differ in level,
  and one level's headings are ``360 / sectors_per_level`` degrees apart. A mostly
  vertical plan takes the level of its id hash.
* **Keep right** (along ``right``): ``keep_right`` times the room. Two UAS on one level
  passing head-on are then ``2 keep_right r`` apart sideways, and any two on one level
  pass ``2 keep_right r sin(a / 2)`` apart for headings ``a`` apart.

The offset is clipped to the room per axis (the tube is an inf-norm ball), and it ramps
in over the first ``ramp_steps`` of the plan's motion and out over its last, by a
min-jerk step, so the wish starts and ends on the plan.
"""

from __future__ import annotations

import copy

import numpy as np

from l2f_core.min_jerk import rest_to_rest
from l2f_deconflict.multi.priority import id_hash
from l2f_deconflict.protocol.grid import PlanGrid

MOVING_M_S = 1e-3
"""A plan state faster than this (inf-norm) is in motion [m/s]."""
VERTICAL_COS = 0.9
"""A plan whose displacement is this close to vertical (|cos| to z) takes x as its frame's
reference instead of z."""


def lane_levels(room: float, spacing: float) -> int:
    """Levels ``spacing`` apart [m] that fit in ``[-room, room]`` [m] (at least 1)."""
    if spacing <= 0.0 or room <= 0.0:
        return 1
    return int(np.floor(2.0 * room / spacing + 1e-9)) + 1


def plan_frame(displacement: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``right`` and ``up`` unit vectors of a plan moving by ``displacement`` (3,) [m]."""
    forward = displacement / np.linalg.norm(displacement)
    ref = np.array([0.0, 0.0, 1.0]) if abs(forward[2]) < VERTICAL_COS else np.array([1.0, 0, 0])
    right = np.cross(forward, ref)
    right /= np.linalg.norm(right)
    return right, np.cross(right, forward)


def lane_offset(
    states: np.ndarray,
    uas_id: int,
    room: float,
    spacing: float,
    keep_right: float = 0.0,
    sectors_per_level: int = 1,
) -> np.ndarray:
    """Offset (3,) [m] of the lane of a plan ``states`` (K, 6) [m, m/s] (module docstring).

    ``room`` [m] is the tube's radius, ``spacing`` [m] the levels' spacing, ``keep_right``
    the share of the room to the right. Zero for a plan that does not move.
    """
    d = states[-1, 0:3] - states[0, 0:3]
    if not np.any(d):
        return np.zeros(3)
    right, up = plan_frame(d)
    levels = lane_levels(room, spacing)
    level = 0.0
    if levels > 1:
        if np.hypot(d[0], d[1]) < abs(d[2]):
            index = id_hash(uas_id) % levels
        else:
            heading = (np.arctan2(d[1], d[0]) + np.pi) / (2.0 * np.pi)  # [0, 1]
            index = int(np.floor(heading * levels * sectors_per_level)) % levels
        level = (index - (levels - 1) / 2.0) * spacing
    return np.clip(level * up + float(keep_right) * room * right, -room, room)


def lane_ramp(plan: PlanGrid, ramp_steps: int) -> np.ndarray:
    """(K, 2) share of a lane's offset along ``plan`` (K states) and its rate [1/s].

    0 before the plan moves, rising to 1 over ``ramp_steps`` by a min-jerk step, 1 while
    it moves, falling back to 0 over its last steps; a plan whose motion is shorter than
    two ramps takes a shorter ramp each way, and one that hardly moves none (all 0). A
    lane with offset ``e`` (3,) [m] is ``plan + [e * ramp[:, 0], e * ramp[:, 1]]``.
    """
    out = np.zeros((plan.states.shape[0], 2))
    moving = np.flatnonzero(np.max(np.abs(plan.states[:, 3:6]), axis=1) > MOVING_M_S)
    if moving.size < 2:
        return out
    first, last = int(moving[0]), int(moving[-1])
    n = min(int(ramp_steps), (last - first) // 2)
    if n < 1:
        return out
    p, v = rest_to_rest(np.zeros(3), np.ones(3), n * plan.dt, plan.dt)
    up = np.column_stack([p[:, 0], v[:, 0]])
    out[first : first + n + 1] = up
    out[first + n + 1 : last - n, 0] = 1.0
    out[last - n : last + 1] = up[::-1] * np.array([1.0, -1.0])
    return out


def laned(plan: PlanGrid, offset: np.ndarray, ramp_steps: int) -> PlanGrid:
    """``plan`` moved by ``offset`` (3,) [m] while it moves, ramped (:func:`lane_ramp`)."""
    out = copy.copy(plan)
    offset = np.asarray(offset, dtype=float)
    if not np.any(offset):
        return out
    ramp = lane_ramp(plan, ramp_steps)
    out.states = plan.states + np.hstack(
        [np.outer(ramp[:, 0], offset), np.outer(ramp[:, 1], offset)]
    )
    return out
