"""The multi-UAS method flown by in-process fleets: delta kept, goals reached, exits counted.

Converging fleets of six or more UAS are chaotic (``test_protocol_fleet.py``), so the
comparison with the shipped pairwise protocol is a rate over :data:`SEEDS`, with the
rates over seeds 0-19 measured by ``python benchmarks/bench_multi.py`` in
``docs/multi.md``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from l2f_core.min_jerk import rest_to_rest
from l2f_deconflict.multi import MultiConfig, make_multi_agents
from l2f_deconflict.protocol import ProtocolConfig
from l2f_deconflict.protocol.fleet_sim import (
    FleetSimConfig,
    PlanSpec,
    converging_fleet,
    run_fleet,
)

pytestmark = pytest.mark.fleet

DT = 0.1
DELTA = 0.1
RHO = 0.19
GOAL_M = 0.2
"""A UAS ends "near its goal" within this inf-norm distance [m]."""
SEEDS = tuple(range(4))
MULTI = MultiConfig(uas_id=1, priority=1, delta=DELTA)
PAIRWISE = ProtocolConfig(
    uas_id=1,
    priority=1,
    delta=DELTA,
    separation_margin=0.04,
    tube_margin=0.02,
    segment_separation=True,
    avoid_others=16,
    candidate_search=4,
)
"""The shipped pairwise protocol compared with."""

_RUNS: dict = {}


def _fly(method: str, plans: dict, key=None, multi: MultiConfig = MULTI):
    """(run, smallest pairwise separation between samples [m]) of ``plans`` (cached by key)."""
    if key is not None and key in _RUNS:
        return _RUNS[key]
    sim = FleetSimConfig(duration_s=10.0, warm_up=True)
    if method == "multi":
        run = run_fleet(plans, multi, sim, agents=make_multi_agents(plans, multi))
    else:
        run = run_fleet(plans, PAIRWISE, sim)
    ids = sorted(plans)
    sep = min(run.pair_min_separation(a, b, True) for a in ids for b in ids if a < b)
    if key is not None:
        _RUNS[key] = (run, sep)
    return run, sep


def _converging(n: int, seed: int) -> dict:
    return {u: replace(s, rho=RHO) for u, s in converging_fleet(n, seed).items()}


def _goal_error(run, plans) -> float:
    return max(
        float(np.max(np.abs(run.flown[u][max(run.flown[u])][0:3] - plans[u].states[-1, 0:3])))
        for u in plans
    )


def test_headon_pair_stays_apart_in_its_tubes_and_reaches_the_goals():
    # Opposite headings fly levels 0.14 m apart inside their tubes: nothing to revise.
    # On one level, after waiting while the conflict lay patience_steps ahead, one of
    # them moves to another lane of its tube (no LP) and the other flies on; without
    # lane changes each revises once with the CA-MPC, inside its tube (rho -
    # tube_margin exceeds delta + margin).
    p1, v1 = rest_to_rest([0.0, 0.0, 1.0], [2.0, 0.02, 1.0], 6.0, DT)
    p2, v2 = rest_to_rest([2.0, 0.0, 1.0], [0.0, -0.02, 1.0], 6.0, DT)
    plans = {
        1: PlanSpec(1.0, DT, np.hstack([p1, v1]), RHO, 1),
        2: PlanSpec(1.0, DT, np.hstack([p2, v2]), RHO, 2),
    }
    for lanes, changes in ((True, True), (False, True), (False, False)):
        run, sep = _fly("multi", plans, multi=replace(MULTI, lanes=lanes, lane_changes=changes))
        assert sep >= DELTA + MULTI.separation_margin - 1e-6
        for u in plans:
            assert run.tube_excess(u) <= -MULTI.tube_margin + 1e-6
            assert run.agents[u].stats["tube_exits"] == 0
        stats = [run.agents[u].stats for u in (1, 2)]
        adopted = [s["adopted"] for s in stats]
        if lanes:
            assert adopted == [0, 0]
        elif changes:
            assert sum(adopted) == 1 and sum(s["lane_changes"] for s in stats) == 1
            assert sum(s["lp_solves"] for s in stats) == 0
        else:
            assert adopted == [1, 1] and all(s["lp_solves"] >= 1 for s in stats)
        assert all((s["waited"] >= 1) != lanes for s in stats)
        assert _goal_error(run, plans) <= 1e-6


@pytest.mark.parametrize("n", [8])
def test_multi_keeps_delta_at_least_as_often_as_pairwise_and_reaches_the_goals(n):
    # Seeds 0-19 (docs/multi.md): the multi method keeps delta in 20/20 runs at n = 6
    # and 8, the pairwise protocol in 19/20 and 17/20; n = 8 is where they differ.
    multi = [_fly("multi", _converging(n, s), ("multi", n, s)) for s in SEEDS]
    pairwise = [_fly("pairwise", _converging(n, s), ("pairwise", n, s)) for s in SEEDS]
    kept_multi = sum(sep >= DELTA for _, sep in multi)
    kept_pairwise = sum(sep >= DELTA for _, sep in pairwise)
    assert kept_multi >= kept_pairwise, (kept_multi, kept_pairwise)
    assert kept_multi >= len(SEEDS) - 1
    at_goal = sum(_goal_error(run, _converging(n, s)) <= GOAL_M for s, (run, _) in
                  zip(SEEDS, multi))  # fmt: skip
    assert at_goal >= len(SEEDS) - 1


@pytest.mark.parametrize("n", [8])
def test_every_trajectory_out_of_its_tube_is_counted(n):
    # A UAS leaves its tube only by a tube exit, holding or flying its plan late, a
    # fallback or a cycle with nothing clear; each is counted in its stats. The blend
    # back to a lane on the edge of the room (keep_right = 1) may pass that edge by a
    # few millimetres, inside the tube's margin.
    for s in SEEDS:
        run, _ = _fly("multi", _converging(n, s), ("multi", n, s))
        for u, agent in run.agents.items():
            kinds = ("tube_exits", "held", "lag_changes", "fallbacks", "uncleared")
            counted = sum(agent.stats[k] for k in kinds)
            if run.tube_excess(u) > -MULTI.tube_margin + 5e-3:
                assert counted > 0, (n, s, u)


def test_exactly_symmetric_circle_of_one_priority_does_not_deadlock():
    # Eight UAS evenly on a circle, one priority, no jitter: the first commitments give
    # every crossing a leader; all pass, keep delta and reach their goals.
    plans = {}
    for i in range(8):
        a = 2 * np.pi * i / 8
        s = np.array([1.5 * np.cos(a), 1.5 * np.sin(a), 1.0])
        e = np.array([-s[0], -s[1], 1.0])
        p, v = rest_to_rest(s, e, 6.0, DT)
        plans[i + 1] = PlanSpec(2.0, DT, np.hstack([p, v]), RHO, 1)
    run, sep = _fly("multi", plans)
    assert sep >= DELTA
    assert _goal_error(run, plans) <= GOAL_M
