"""The multi-UAS method's parts: screening, priority order, brake fallback, stopped
look-aheads, the check, the late plan and the layer."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from l2f_core.min_jerk import rest_to_rest
from l2f_core.model import DoubleIntegrator
from l2f_deconflict.multi import (
    MultiAgent,
    MultiConfig,
    Obstacles,
    brake_inputs,
    brake_to_hover,
    clear,
    conflicts,
    id_hash,
    in_reach,
    in_reach_loop,
    nearest,
    outranks,
    rank,
    stop_tail,
    window_gaps,
)
from l2f_deconflict.protocol import LookAheadData, Source

DT = 0.1
N = 40
MODEL = DoubleIntegrator(dt=DT)


def _line(start, velocity, n=N):
    """(n+1, 6) states at constant velocity from ``start``."""
    t = DT * np.arange(n + 1)[:, None]
    v = np.asarray(velocity, dtype=float)
    return np.hstack([np.asarray(start, dtype=float) + t * v, np.tile(v, (n + 1, 1))])


def test_vectorised_screening_equals_the_loop():
    rng = np.random.default_rng(3)
    for _ in range(20):
        mine = rng.uniform(-5, 5, (N + 1, 6))
        theirs = rng.uniform(-5, 5, (int(rng.integers(0, 30)), N + 1, 6))
        reach = float(rng.uniform(0.1, 8.0))
        assert np.array_equal(in_reach(mine, theirs, reach), in_reach_loop(mine, theirs, reach))
        gaps = window_gaps(mine, theirs)
        loop = [np.max(np.abs(t[:, 0:3] - mine[:, 0:3]), axis=1).min() for t in theirs]
        assert np.allclose(gaps, loop)
        assert list(nearest(gaps, 5)) == list(np.argsort(gaps, kind="stable")[:5])


def test_reach_covers_what_two_uas_can_close_over_the_horizon():
    cfg = MultiConfig(uas_id=1, priority=1)
    assert cfg.reach == pytest.approx(cfg.resolve_delta + 2 * cfg.v_max * N * DT)
    mine = _line([0, 0, 1], [0, 0, 0])[None][0]
    just_out = _line([cfg.reach + 1e-3, 0, 1], [0, 0, 0])[None]
    just_in = _line([cfg.reach - 1e-3, 0, 1], [0, 0, 0])[None]
    assert not in_reach(mine, just_out, cfg.reach)[0]
    assert in_reach(mine, just_in, cfg.reach)[0]


def test_priority_order_is_the_same_on_both_sides_and_total():
    rng = np.random.default_rng(0)
    for _ in range(200):
        a, b = (int(x) for x in rng.choice(1000, 2, replace=False) + 1)
        pa, pb = (int(x) for x in rng.integers(0, 3, 2))
        assert outranks(pa, a, pb, b) != outranks(pb, b, pa, a)
    ids = list(range(1, 40))
    ordered = sorted(ids, key=lambda u: rank(5, u))
    for i, u in enumerate(ordered):
        for w in ordered[i + 1 :]:
            assert outranks(5, w, 5, u) and not outranks(5, u, 5, w)
    assert outranks(2, 1, 1, 2)  # the configured priority comes first


def test_tie_break_breaks_a_symmetric_pair_and_scatters_the_circle():
    # Two UAS of one priority: exactly one yields, and both agree which.
    assert outranks(1, 3, 1, 7) == (not outranks(1, 7, 1, 3))
    # Around a circle numbered 1..16 in order the hash does not follow the numbering.
    order = sorted(range(1, 17), key=lambda u: rank(1, u))
    assert order != list(range(1, 17)) and order != list(range(16, 0, -1))
    assert id_hash(5) == id_hash(5) != id_hash(6)
    with pytest.raises(ValueError, match="peer_id"):
        outranks(1, 4, 1, 4)


@pytest.mark.parametrize("seed", range(5))
def test_brake_to_hover_keeps_the_limits_and_comes_to_rest_on_its_path(seed):
    rng = np.random.default_rng(seed)
    x0 = np.r_[rng.uniform(-3, 3, 3), rng.uniform(-MODEL.v_max, MODEL.v_max, 3)]
    u = brake_inputs(MODEL, x0, N)
    states = brake_to_hover(MODEL, x0, N)
    assert np.all(np.abs(u) <= np.asarray(MODEL.u_max) + 1e-12)
    assert np.all(np.abs(states[:, 3:6]) <= np.asarray(MODEL.v_max) + 1e-12)
    assert np.array_equal(states[-1, 3:6], np.zeros(3))
    assert np.allclose(states, MODEL.simulate(x0, u))
    # Along its path: every position on the ray from p0 along v0.
    d = states[:, 0:3] - x0[0:3]
    along = d @ x0[3:6] / float(x0[3:6] @ x0[3:6])
    assert np.allclose(d, along[:, None] * x0[3:6], atol=1e-9)
    assert np.all(np.diff(along) >= -1e-12)
    # At rest within the time u_max allows (|v| / u_max, one step of rounding up).
    stop = int(np.argmax(np.all(states[:, 3:6] == 0.0, axis=1)))
    assert stop <= int(np.ceil(np.max(np.abs(x0[3:6])) / 5.9 / DT)) + 1


def test_brake_to_hover_from_rest_stays_put():
    x0 = np.array([1.0, 2.0, 1.0, 0.0, 0.0, 0.0])
    assert np.array_equal(brake_to_hover(MODEL, x0, N), np.tile(x0, (N + 1, 1)))
    with pytest.raises(ValueError, match="x0"):
        brake_to_hover(MODEL, np.array([np.nan, 0, 0, 0, 0, 0]), N)


def test_check_refuses_a_lookahead_within_delta_of_a_committed_one():
    limit = 0.14
    mine = _line([0, 0, 1], [0.5, 0, 0])
    committed = _line([0.0, limit - 0.01, 1], [0.5, 0, 0])
    apart = _line([0.0, limit + 0.01, 1], [0.5, 0, 0])
    assert not clear(mine, Obstacles(np.array([2]), committed[None]), limit, DT)
    assert clear(mine, Obstacles(np.array([2]), apart[None]), limit, DT)
    both = Obstacles(np.array([2, 3]), np.stack([apart, committed]))
    assert list(conflicts(mine, both, limit, DT) >= 0) == [False, True]


def test_check_sees_a_pass_through_between_samples():
    # Head-on at 4 m/s closing: the samples straddle the crossing 0.2 m either side, the
    # segment between them passes through the other UAS.
    mine = _line([-2.0, 0, 1], [2.0, 0, 0])
    theirs = _line([2.0, 0.0, 1], [-2.0, 0, 0])
    theirs[:, 0] += 0.2  # samples: ..., -0.2, +0.2, ... relative to mine
    p = np.abs(mine[:, 0:3] - theirs[:, 0:3]).max(axis=1)
    assert p.min() >= 0.19  # every sample apart
    obstacle = Obstacles(np.array([2]), theirs[None])
    assert not clear(mine, obstacle, 0.14, DT)


@pytest.mark.parametrize("seed", range(5))
def test_stopped_lookahead_rests_over_its_last_steps_within_the_limits(seed):
    cfg = MultiConfig(uas_id=1, priority=1)
    rng = np.random.default_rng(seed)
    states = _line(rng.uniform(-3, 3, 3), rng.uniform(-MODEL.v_max, MODEL.v_max, 3))
    start = N - cfg.stop_steps
    out = stop_tail(MODEL, states, start)
    assert np.array_equal(out[: start + 1], states[: start + 1])
    # At rest for the last lead_steps: the look-ahead sent lead_steps earlier ends at rest.
    assert np.array_equal(out[N - cfg.lead_steps :, 3:6], np.zeros((cfg.lead_steps + 1, 3)))
    assert np.all(np.abs(np.diff(out[:, 3:6], axis=0)) / DT <= 5.9 + 1e-9)
    with pytest.raises(ValueError, match="start"):
        stop_tail(MODEL, states, N)


def _lookahead(uid, priority, states, t0):
    return LookAheadData(uid, priority, 1, Source.PLAN, t0, DT, 0.19, 0.5, states, states[:, 0:3])


def _window(agent, k_a):
    return agent.intended.at_steps(np.arange(k_a, k_a + N + 1))


def test_agent_commits_only_a_stopped_lookahead_clear_of_every_committed_one():
    cfg = MultiConfig(uas_id=1, priority=1)
    agent = MultiAgent(cfg)
    plan = _line([-1.0, 0.0, 1.0], [0.5, 0, 0], 80)
    agent.set_plan(0.0, DT, plan, 0.19)
    # A UAS of either rank hovering on the plan's path, 1 m ahead.
    other = _line([0.0, 0.0, 1.0], [0, 0, 0], 80)
    agent.on_lookahead(_lookahead(2, 0, other[: N + 1], 0.0), 0.0)
    acts = agent.tick(0.0)
    assert acts.adoptions and agent.stats["adopted"] == 1
    k_a = cfg.lead_steps
    mine = _window(agent, k_a)
    obstacle = Obstacles(np.array([2]), other[k_a : k_a + N + 1][None])
    assert clear(mine, obstacle, cfg.resolve_delta, DT)
    assert np.array_equal(mine[N - cfg.lead_steps :, 3:6], np.zeros((cfg.lead_steps + 1, 3)))
    # The hovering UAS finds the committed look-ahead clear of its own: it needs no LP.
    high = MultiAgent(MultiConfig(uas_id=2, priority=2))
    high.set_plan(0.0, DT, other, 0.19)
    high.on_lookahead(agent.lookahead(0.0), 0.0)
    assert not high.tick(0.0).adoptions
    assert high.stats["extended"] == 1 and high.stats["lp_solves"] == 0


def test_agent_with_nothing_clear_brakes_on_its_committed_lookahead_and_flies_its_plan_late():
    cfg = MultiConfig(uas_id=1, priority=1, layer_m=0.0)
    agent = MultiAgent(cfg)
    plan = _line([-1.0, 0.0, 1.0], [0.5, 0, 0], 160)
    agent.set_plan(0.0, DT, plan, 0.19)
    agent.tick(0.0)
    committed = _window(agent, cfg.lead_steps)
    # A wall across the path just beyond where the committed look-ahead stops: the next
    # one, stopping a step further, is not clear. The conflict is at the window's end, so
    # the UAS waits it out on its committed look-ahead (no LP) ...
    x_wall = committed[-1, 0] + cfg.resolve_delta + 0.03
    wall = [
        _line([x_wall, y, z], [0, 0, 0], 160)
        for y in np.arange(-2.0, 2.01, 0.2)
        for z in np.arange(0.0, 2.01, 0.2)
    ]
    for i, w in enumerate(wall):
        agent.on_lookahead(_lookahead(100 + i, 9, w[: N + 1], 0.1), 0.1)
    solves = agent.stats["lp_solves"]
    agent.tick(0.1)
    assert agent.stats["waited"] == 1 and agent.stats["lp_solves"] == solves
    held = _window(agent, cfg.lead_steps + 1)
    assert np.array_equal(held[:-1], committed[1:])
    # ... while the committed look-ahead moves on patience_steps before it brakes; then
    # the LP finds nothing clear, and it holds, braking.
    for m in range(2, N):
        for i, w in enumerate(wall):
            agent.on_lookahead(_lookahead(100 + i, 9, w[: N + 1], 0.1 * m), 0.1 * m)
        agent.tick(0.1 * m)
    assert agent.stats["waited"] >= N - cfg.stop_steps - cfg.patience_steps
    assert agent.stats["held"] >= 1 and agent.stats["uncleared"] == 0
    # The wall stays 5.5 s, then its look-aheads expire: the UAS, stopped 1 s and more
    # behind its plan, flies the plan that late.
    for m in range(N, 80):
        if m <= 55:
            for i, w in enumerate(wall):
                agent.on_lookahead(_lookahead(100 + i, 9, w[: N + 1], 0.1 * m), 0.1 * m)
        agent.tick(0.1 * m)
    assert agent.stats["uncleared"] == 0 and agent.lag >= 10
    k_a = 79 + cfg.lead_steps
    late = plan[k_a - agent.lag : k_a - agent.lag + N - cfg.stop_steps, 0:3]
    off = np.max(np.abs(_window(agent, k_a)[: N - cfg.stop_steps, 0:3] - late))
    assert off <= 0.19, off


def test_a_plan_moving_from_its_first_step_is_flown_on_time():
    # Before its first cycle a UAS' committed look-ahead hovers at the plan's start, so
    # the plan (moving from t0 = 0, as plan files from elsewhere may) is lead_steps ahead.
    # Where it has barely moved, no lag is hardly farther than that one: the UAS takes no
    # lag, and flies the plan on time, inside its tube.
    cfg = MultiConfig(uas_id=1, priority=1)
    p, v = rest_to_rest(np.array([0.0, 0.0, 1.0]), np.array([3.0, 0.0, 1.0]), 4.0, DT)
    agent = MultiAgent(cfg)
    agent.set_plan(0.0, DT, np.hstack([p, v]), 0.19)
    flown = []
    for m in range(len(p)):
        agent.tick(0.1 * m)
        flown.append(agent.setpoint(0.1 * m).position)
    assert agent.lag == 0 and agent.stats["lag_changes"] == 0
    assert np.max(np.abs(np.array(flown) - p)) <= 0.19 - cfg.tube_margin


def _searches_before_a_wall(cfg: MultiConfig, solves: list | None = None) -> list[int]:
    """Cycles that solved an LP while a wall stands just beyond the committed look-ahead.

    ``solves``, when given, gets each cycle's LP solves.
    """
    agent = MultiAgent(cfg)
    agent.set_plan(0.0, DT, _line([-1.0, 0.0, 1.0], [0.5, 0, 0], 160), 0.19)
    agent.tick(0.0)
    x_wall = _window(agent, cfg.lead_steps)[-1, 0] + cfg.resolve_delta + 0.03
    wall = [
        _line([x_wall, y, z], [0, 0, 0], 160)
        for y in np.arange(-1.0, 1.01, 0.2)
        for z in np.arange(0.4, 1.61, 0.2)
    ]
    searched, adopted = [], agent.stats["adopted"]
    for m in range(1, 60):
        for i, w in enumerate(wall):
            agent.on_lookahead(_lookahead(100 + i, 9, w[: N + 1], 0.1 * m), 0.1 * m)
        before = agent.stats["lp_solves"]
        agent.tick(0.1 * m)
        if agent.stats["lp_solves"] > before:
            searched.append(m)
        if solves is not None:
            solves.append(agent.stats["lp_solves"] - before)
    assert agent.stats["held"] == 59 and agent.stats["adopted"] == adopted
    return searched


WALLED = MultiConfig(
    uas_id=1,
    priority=1,
    layer_m=0.0,
    patience_steps=1000,
    exit_tube_radius=0.3,
    lane_changes=False,
    cycle_lp_budget=0,
)
"""Before the wall of :func:`_searches_before_a_wall`: no layer, no wait, no lane change,
no LP budget."""


def test_a_search_that_finds_nothing_is_retried_after_doubling_holds():
    # The wall spans more than the widest tube: no revision is ever clear (without lane
    # changes, whose lanes behind the plan stop short of the wall), the UAS holds.
    cfg = WALLED
    every = _searches_before_a_wall(replace(cfg, hold_backoff=1))
    assert every == list(range(1, 60))
    backed_off = _searches_before_a_wall(replace(cfg, hold_backoff=8))
    assert backed_off == [1, 2, 4, 8, 16, 24, 32, 40, 48, 56]


def test_a_search_beyond_the_lp_budget_goes_on_over_the_next_cycles():
    cfg = replace(WALLED, hold_backoff=8)
    whole = []
    _searches_before_a_wall(cfg, whole)
    budget = 2
    spread = []
    searched = _searches_before_a_wall(replace(cfg, cycle_lp_budget=budget), spread)
    # One search of the unlimited UAS takes many LPs in one cycle; with the budget no
    # cycle starts an LP after the second (one solve is up to two LPs: the least slack,
    # then the smoothest of those), and the search runs on over consecutive cycles
    # before the first back-off.
    assert max(whole) > 3 * budget
    assert max(spread) <= budget + 1
    first_search = next(i for i, m in enumerate(searched) if searched[i + 1] > m + 1) + 1
    assert first_search >= max(whole) // (budget + 1)
    assert searched[first_search] > searched[first_search - 1] + 1  # then it backs off


def test_agent_tries_the_layer_when_nothing_in_the_plane_is_clear():
    # Without lane changes: a lane one level up or down passes the wall inside the tube
    # (test_multi_lanes.py).
    cfg = MultiConfig(uas_id=1, priority=1, exit_tube_radius=0.3, lane_changes=False)
    plan = _line([-1.0, 0.0, 1.0], [1.0, 0, 0], 80)
    # A wall across the path at this UAS' altitude only: over or under it is clear.
    wall = [_line([0.4, y, 1.0], [0, 0, 0], 80) for y in np.arange(-1.0, 1.01, 0.1)]
    flown = {}
    for layer in (0.0, 0.3):
        agent = MultiAgent(replace(cfg, layer_m=layer))
        agent.set_plan(0.0, DT, plan, 0.19)
        # The search spans cycles where it needs more LPs than the cycle's budget.
        for m in range(12):
            for i, w in enumerate(wall):
                agent.on_lookahead(_lookahead(100 + i, 9, w[: N + 1], 0.1 * m), 0.1 * m)
            agent.tick(0.1 * m)
            if agent.stats["layered"]:
                break
        flown[layer] = (agent.stats["layered"], _window(agent, m + cfg.lead_steps))
    assert flown[0.0][0] == 0 and flown[0.3][0] == 1
    z = flown[0.3][1][:, 2]
    assert np.max(np.abs(z - 1.0)) >= 0.14  # over or under the wall


def test_agent_interface_and_bad_input():
    agent = MultiAgent(MultiConfig(uas_id=3, priority=0))
    assert agent.lookahead(0.0) is None and agent.setpoint(0.0) is None
    agent.set_plan(0.0, DT, _line([0, 0, 1], [0.2, 0, 0], 20), 0.1)
    assert agent.conflict_request(0.0) is None and not agent.busy
    la = agent.lookahead(0.05)
    assert la.states.shape == (N + 1, 6) and la.uas_id == 3
    with pytest.raises(ValueError, match="odometry"):
        agent.on_odometry(0.0, np.zeros(5))
    bad = (
        ("max_neighbours", 0),
        ("delta", -0.1),
        ("policy", "milp"),
        ("exit_tube_radius", float("nan")),
        ("lag_search_steps", 0),
        ("layer_m", -0.1),
        ("patience_steps", 0),
        ("face_restarts", 7),
        ("restart_shift_m", float("inf")),
        ("hold_backoff", 0),
        ("cycle_lp_budget", -1),
        ("silent_after_s", float("nan")),
        ("keep_right", 1.5),
        ("keep_right", float("nan")),
        ("sectors_per_level", 0),
        ("horizon", 5),
    )
    for field, value in bad:
        with pytest.raises(ValueError, match=field):
            MultiConfig(uas_id=1, priority=1, **{field: value})


@pytest.mark.parametrize("first", [1, 2])
def test_two_commitments_that_cross_are_uncrossed_by_the_first_to_cycle(first):
    # Each UAS commits without the other's look-ahead (lost on the link): the two cross.
    # Once both are heard, the first to cycle revises clear of the other, and the other
    # then finds its own clear again and goes on with it.
    plans = {
        1: _line([-1.0, 0.0, 1.0], [0.5, 0, 0], 80),
        2: _line([1.0, 0.0, 1.0], [-0.5, 0, 0], 80),
    }
    agents = {u: MultiAgent(MultiConfig(uas_id=u, priority=1)) for u in plans}
    for u, agent in agents.items():
        agent.set_plan(0.0, DT, plans[u], 0.19)
        agent.tick(0.0)
    k_a = agents[1].config.lead_steps + 1
    limit = agents[1].config.resolve_delta
    crossing = Obstacles(np.array([2]), _window(agents[2], k_a)[None])
    assert not clear(_window(agents[1], k_a), crossing, limit, DT)
    adopted = {u: a.stats["adopted"] for u, a in agents.items()}
    las = {u: a.lookahead(0.1) for u, a in agents.items()}
    for u in (first, 3 - first):
        agents[u].on_lookahead(las[3 - u], 0.1)
        agents[u].tick(0.1)
        las[u] = agents[u].lookahead(0.1)
        agents[3 - u].on_lookahead(las[u], 0.1)
    assert agents[first].stats["adopted"] == adopted[first] + 1
    assert agents[3 - first].stats["adopted"] == adopted[3 - first]
    other = Obstacles(np.array([2]), _window(agents[2], k_a)[None])
    assert clear(_window(agents[1], k_a), other, limit, DT)
