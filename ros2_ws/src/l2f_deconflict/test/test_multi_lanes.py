"""Lanes inside the tube, lane changes, the wait before an LP, and the faces' restarts."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from l2f_core.min_jerk import rest_to_rest
from l2f_deconflict.multi import (
    RESTARTS,
    MultiAgent,
    MultiConfig,
    Obstacles,
    clear,
    lane_lattice,
    lane_levels,
    lane_offset,
    lane_windows,
    laned,
    nearest_first,
    restart_windows,
)
from l2f_deconflict.protocol import LookAheadData, PlanGrid, Source

DT = 0.1
SPACING = 0.14


def _plan(start, goal, duration=6.0):
    p, v = rest_to_rest(np.asarray(start, float), np.asarray(goal, float), duration, DT)
    return np.hstack([p, v])


def test_levels_fill_the_tube_spacing_apart():
    assert lane_levels(0.23, SPACING) == 4  # -0.21, -0.07, 0.07, 0.21
    assert lane_levels(0.17, SPACING) == 3
    assert lane_levels(0.07, SPACING) == 2  # -0.07, 0.07
    assert lane_levels(0.06, SPACING) == 1
    assert lane_levels(0.0, SPACING) == 1


def _heading_plans(count):
    angles = np.linspace(0.0, 2 * np.pi, count, endpoint=False) + 0.01
    dirs = np.stack([np.cos(angles), np.sin(angles), np.zeros(count)], axis=1)
    return angles, dirs, [_plan(-3.0 * d, 3.0 * d) for d in dirs]


def test_semicircular_levels_keep_opposite_headings_apart():
    room = 0.23
    _, _, plans = _heading_plans(32)
    offsets = np.array([lane_offset(p, 1, room, SPACING) for p in plans])
    assert np.allclose(offsets[:, 0:2], 0.0) and np.all(np.abs(offsets) <= room + 1e-12)
    assert len(set(np.round(offsets[:, 2], 9))) == 4
    half = len(plans) // 2
    assert np.all(np.abs(offsets[:half, 2] - offsets[half:, 2]) >= SPACING - 1e-9)
    # A tube too thin for two levels flies the plan.
    assert not np.any(lane_offset(_plan([0, 0, 1], [3, 0, 1]), 1, 0.06, SPACING))


def test_lanes_of_headings_a_sector_apart_pass_spacing_apart():
    # Two UAS meeting at one point at once pass at least SPACING apart (inf-norm) on their
    # lanes unless their headings share a sector: adjacent sectors differ in level, and one
    # level's headings, 90 degrees apart, pass on their keep-right offsets.
    room, per_level = 0.23, 4
    angles, dirs, plans = _heading_plans(64)
    offsets = np.array([lane_offset(p, 1, room, SPACING, 1.0, per_level) for p in plans])
    assert np.all(np.abs(offsets) <= room + 1e-12)
    sector = np.floor((angles + np.pi) / (2 * np.pi) * 4 * per_level).astype(int) % 16
    t = np.linspace(-3.0, 3.0, 6001)[:, None]
    for i in range(len(plans)):
        for j in range(i + 1, len(plans)):
            gap = np.max(np.abs(t * (dirs[i] - dirs[j]) + offsets[i] - offsets[j]), axis=1).min()
            if sector[i] != sector[j]:
                assert gap >= SPACING - 1e-3, (i, j, gap)
    # Without keep-right those 90 degrees apart on one level meet.
    flat = np.array([lane_offset(p, 1, room, SPACING, 0.0, per_level) for p in plans])
    assert np.max(np.abs(flat[0] - flat[16])) < 1e-12


def test_a_vertical_plan_takes_the_level_of_its_id_hash_across_its_motion():
    plan = _plan([0, 0, 0.5], [0.1, 0, 3.5])
    forward = (plan[-1, 0:3] - plan[0, 0:3]) / np.linalg.norm(plan[-1, 0:3] - plan[0, 0:3])
    got = [lane_offset(plan, uid, 0.23, SPACING) for uid in range(1, 40)]
    assert len({tuple(np.round(o, 9)) for o in got}) == 4  # spread over the levels, by id
    assert all(abs(float(o @ forward)) < 0.01 for o in got)  # across the motion, not along it


def test_a_laned_plan_starts_and_ends_on_the_plan_and_is_flyable():
    states = _plan([0, 0, 1], [4, 0, 1])
    start = np.vstack([np.tile(states[0], (10, 1)), states])  # 1 s hover first
    plan = PlanGrid(0.0, DT, start, 0.25, DT)
    offset = np.array([0.0, -0.23, 0.21])
    out = laned(plan, offset, 10)
    assert np.allclose(out.states[:11], plan.states[:11])
    assert np.allclose(out.states[-1], plan.states[-1])
    shift = out.states[:, 0:3] - plan.states[:, 0:3]
    assert np.allclose(shift[len(shift) // 2], offset)
    assert np.all(shift[:, 2] >= -1e-12) and np.all(shift[:, 1] <= 1e-12)
    # Velocity is the derivative of the moved position, and the ramp stays in the limits.
    for axis in (1, 2):
        v = out.states[:, 3 + axis] - plan.states[:, 3 + axis]
        assert np.allclose(np.gradient(shift[:, axis], DT), v, atol=0.05)
        assert np.max(np.abs(np.diff(v)) / DT) <= 5.9
    assert laned(plan, np.zeros(3), 10).states is plan.states


def test_restart_windows_shift_ahead_first_in_the_frame_of_the_heading():
    x_plan = np.zeros((41, 6))
    x_plan[:, 1] = np.linspace(0.0, 4.0, 41)  # heading +y
    window = x_plan.copy()
    out = restart_windows(x_plan, window, 5, 0.3, 10)
    assert len(out) == 5 and restart_windows(x_plan, window, 0, 0.3, 10) == []
    ahead = out[0] - window
    assert np.allclose(ahead[0], 0.0)
    assert np.allclose(ahead[10:, 0:3], [0.0, 0.3, 0.0])
    # (ahead, left) = (1, -1): ahead and to the right; right of +y is +x.
    assert RESTARTS[1] == (1.0, -1.0)
    assert np.allclose(out[1][-1, 0:3] - window[-1, 0:3], [0.3, 0.3, 0.0])


def _fly_pair(cfg: MultiConfig, plans: dict, seconds: float):
    """Two agents cycling in turn, each hearing the other's look-ahead at once."""
    agents = {}
    for uid, states in plans.items():
        agents[uid] = MultiAgent(replace(cfg, uas_id=uid, priority=1))
        agents[uid].set_plan(1.0, DT, states, 0.25)
    flown = {uid: [] for uid in agents}
    for m in range(int(seconds / DT)):
        now = m * DT
        for uid, agent in agents.items():
            agent.tick(now)
            la = agent.lookahead(now)
            for other in agents:
                if other != uid:
                    agents[other].on_lookahead(la, now)
        for uid, agent in agents.items():
            flown[uid].append(agent.setpoint(now).position)
    return agents, {u: np.array(p) for u, p in flown.items()}


def test_head_on_pair_passes_on_its_lanes_without_an_lp():
    plans = {1: _plan([-3, 0, 1.5], [3, 0, 1.5]), 2: _plan([3, 0.02, 1.5], [-3, 0.02, 1.5])}
    cfg = MultiConfig(uas_id=1, priority=1)
    runs = {}
    for lanes in (True, False):
        agents, flown = _fly_pair(replace(cfg, lanes=lanes), plans, 9.0)
        gap = np.max(np.abs(flown[1] - flown[2]), axis=1).min()
        assert gap >= cfg.resolve_delta - 1e-6
        runs[lanes] = sum(a.stats["adopted"] for a in agents.values())
    # On their lanes the two look-aheads never meet; on the plans one of them revises.
    assert runs[True] == 0 and runs[False] >= 1


def test_lane_windows_leave_the_committed_state_onto_each_lane_nearest_first():
    offsets = lane_lattice(0.23, SPACING)
    assert offsets.shape == (64, 3)
    assert np.allclose(np.unique(offsets), [-0.21, -0.07, 0.07, 0.21])
    order = nearest_first(offsets, np.array([0.07, 0.07, 0.07]))
    assert len(order) == 63  # the lane the UAS is on is left out
    dist = np.linalg.norm(offsets[order] - 0.07, axis=1)
    assert np.all(np.diff(dist) >= 0) and dist[0] == pytest.approx(SPACING)
    centres = _plan([0, 0, 1], [4, 0, 1], 4.0)[:41]
    ramp = np.column_stack([np.ones(41), np.zeros(41)])  # on the lanes all along
    start = centres[0] + np.array([0.0, 0.07, 0.07, 0.0, 0.1, 0.0])
    windows = lane_windows(start, centres, ramp, offsets[order], DT, 10)
    assert np.array_equal(windows[:, 0], np.tile(start, (63, 1)))
    assert np.allclose(windows[:, 10:, 0:3] - centres[None, 10:, 0:3], offsets[order][:, None])
    accel = np.abs(np.diff(windows[:, :, 3:6], axis=1)).max() / DT
    assert accel <= 5.9


def _fly_to_a_wall(cfg: MultiConfig, age_s: float):
    """A UAS flying at a wall across its path at its altitude only, the wall's hovering
    look-aheads ``age_s`` old when heard: (stats, largest offset from the plan [m])."""
    plan = _plan([-1.0, 0, 1], [3.0, 0, 1], 4.0)
    grid = PlanGrid(0.0, DT, plan, 0.25, DT)
    wall = np.stack([np.tile([1.0, y, 1.0, 0, 0, 0], (41, 1)) for y in np.arange(-1, 1.01, 0.1)])
    agent = MultiAgent(cfg)
    agent.set_plan(0.0, DT, plan, 0.25)
    off = []
    for m in range(60):
        now = 0.1 * m
        for i, w in enumerate(wall):
            la = LookAheadData(100 + i, 9, 1, Source.PLAN, now - age_s, DT, 0.25, 5.0, w, w[:, :3])
            agent.on_lookahead(la, now)
        agent.tick(now)
        window = agent.intended.at_steps(np.arange(m, m + 41))
        assert clear(window, Obstacles(np.arange(len(wall)), wall), cfg.resolve_delta, DT)
        off.append(np.abs(agent.setpoint(now).position - grid.at_steps([m])[0, 0:3]))
    return agent.stats, float(np.max(off))


def test_a_uas_changes_to_a_lane_of_its_tube_before_any_lp_and_stays_on_it():
    # A level up or down passes the wall inside the tube: one revision, no LP, and the
    # UAS stays on that lane (no further revision). Without lane changes the CA-MPC
    # finds its way.
    cfg = MultiConfig(uas_id=1, priority=1, lanes=False)
    stats, off = _fly_to_a_wall(cfg, 0.0)
    assert stats["lane_changes"] == 1 and stats["adopted"] == 1 and stats["lp_solves"] == 0
    assert off <= cfg.tube_radius(0.25) + 1e-9
    stats, _ = _fly_to_a_wall(replace(cfg, lane_changes=False), 0.0)
    assert stats["lp_solves"] >= 1 and stats["lane_changes"] == 0


def test_no_lane_change_while_the_neighbours_look_aheads_arrive_late():
    # Heard 0.3 s after they were sent (lead_steps is 0.2 s): the neighbours may hold a
    # look-ahead of this UAS as old, so only the CA-MPC revises; 0.2 s old is fresh.
    cfg = MultiConfig(uas_id=1, priority=1, lanes=False)
    late, _ = _fly_to_a_wall(cfg, 0.3)
    assert late["lane_changes"] == 0 and late["lp_solves"] >= 1
    fresh, _ = _fly_to_a_wall(cfg, cfg.lead_steps * DT)
    assert fresh["lane_changes"] == 1 and fresh["lp_solves"] == 0


def test_no_lane_change_until_every_uas_of_the_fleet_is_heard():
    # The wall is 21 UAS; a fleet of 23 has one this UAS has not heard, which may fly the
    # lane it would take.
    cfg = MultiConfig(uas_id=1, priority=1, lanes=False)
    unheard, _ = _fly_to_a_wall(replace(cfg, fleet_size=23), 0.0)
    assert unheard["lane_changes"] == 0 and unheard["lp_solves"] >= 1
    heard, _ = _fly_to_a_wall(replace(cfg, fleet_size=22), 0.0)
    assert heard["lane_changes"] == 1 and heard["lp_solves"] == 0
