"""The protocol flown by in-process fleets (no ROS): what is flown stays separated and in tubes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from l2f_core.min_jerk import rest_to_rest
from l2f_deconflict.campc import CampcConfig, CampcSolver
from l2f_deconflict.protocol import (
    OTHERS_RULES,
    EventCode,
    PlanGrid,
    ProtocolAgent,
    ProtocolConfig,
    min_separation,
)
from l2f_deconflict.protocol.fleet_sim import (
    FleetSimConfig,
    PlanSpec,
    converging_fleet,
    make_agents,
    run_fleet,
)

DT = 0.1
DELTA = 0.1
BASE = ProtocolConfig(uas_id=1, priority=1, delta=DELTA)
SHIPPED = dict(
    separation_margin=0.04,
    tube_margin=0.02,
    segment_separation=True,
    avoid_others=3,
    candidate_search=4,
)
"""The ProtocolConfig fields of the shipped scenarios (config/onboard.yaml)."""


def headon() -> dict[int, PlanSpec]:
    p1, v1 = rest_to_rest([0.0, 0.0, 1.0], [2.0, 0.02, 1.0], 6.0, DT)
    p2, v2 = rest_to_rest([2.0, 0.0, 1.0], [0.0, -0.02, 1.0], 6.0, DT)
    return {
        1: PlanSpec(3.037, DT, np.hstack([p1, v1]), 0.06, 1),
        2: PlanSpec(3.371, DT, np.hstack([p2, v2]), 0.07, 2),
    }


def _codes(run):
    return [e.code for _, _, e in run.events]


def _assert_safe(run, ids):
    for a in ids:
        assert run.tube_excess(a) <= 1e-6
        for b in ids:
            if a < b:
                assert run.pair_min_separation(a, b) >= DELTA, (a, b)


def test_the_plans_alone_conflict():
    # Flown as planned (no exchange), the pair comes closer than delta: the tests below
    # are not vacuous.
    plans = {u: PlanGrid(s.t0, s.dt, s.states, s.rho, DT) for u, s in headon().items()}
    ks = np.arange(0, 120)
    assert min_separation(plans[1].at_steps(ks), plans[2].at_steps(ks)) < 0.03
    for n in (3, 4):
        grids = [PlanGrid(s.t0, s.dt, s.states, s.rho, DT) for s in converging_fleet(n).values()]
        assert min_separation(grids[0].at_steps(ks), grids[1].at_steps(ks)) < DELTA


def test_margins_and_segments_keep_the_flown_pair_apart_between_samples():
    # Wider tubes (the shipped missions have rho ~ 0.19 m): room for delta + margins.
    plans = {u: replace(s, rho=0.15) for u, s in headon().items()}
    margin, shrink = 0.03, 0.01
    cfg = replace(BASE, separation_margin=margin, tube_margin=shrink, segment_separation=True)
    run = run_fleet(plans, cfg, FleetSimConfig(duration_s=11.0))
    assert run.adoptions()
    assert EventCode.RESOLUTION_FAILED not in _codes(run)
    assert run.pair_min_separation(1, 2, between_samples=True) >= DELTA + margin - 1e-6
    for u in (1, 2):
        assert run.tube_excess(u) <= -shrink + 1e-6  # inside the shrunk tube


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_three_uas_with_shipped_settings_separate_between_samples(seed):
    # Margins, segments, avoid_others and the candidate search (the shipped scenarios'
    # settings), tubes like the shipped missions': three UAS crossing one point fly apart
    # along the whole trajectory.
    plans = {u: replace(s, rho=0.19) for u, s in converging_fleet(3, seed).items()}
    cfg = replace(BASE, **SHIPPED)
    run = run_fleet(plans, cfg, FleetSimConfig(duration_s=10.0))
    for a, b in ((1, 2), (1, 3), (2, 3)):
        assert run.pair_min_separation(a, b, between_samples=True) >= DELTA, (a, b)


def test_lookahead_triggered_request_checks_only_the_arriving_peer():
    agents = make_agents(converging_fleet(3, 0), BASE)
    now = 2.3  # the crossing (about 5 s) is in the window of everyone
    las = {u: a.lookahead(now) for u, a in agents.items()}
    low = agents[1]
    for u in (2, 3):
        low.on_lookahead(las[u], now)
    full = low.conflict_request(now)
    assert full is not None
    for u in (2, 3):  # each arrival that reveals a conflict asks the cycle's question
        assert low.conflict_request(now, u).peer == full.peer
    # A peer that arrives without a conflict with us starts nothing.
    far = replace(las[3], states=las[3].states + np.array([0, 0, 5.0, 0, 0, 0]), sequence=99)
    low.on_lookahead(far, now)
    assert low.conflict_request(now, 3) is None
    assert low.conflict_request(now).peer == 2


def test_candidate_search_separates_six_uas_crossing_one_point():
    # Six UAS converging on one point: with the policy's decisions only, greedy keeps
    # proposing faces the pair cannot fly (failed exchanges cycle after cycle); the
    # emulated candidate search separates every pair along the whole trajectory. (With
    # the paper's LP as CA-MPC and the further peers weighed 0.3 in CA-MPC_2, this seed
    # is the one of 20 that loses delta, 0.096 m: weighed as the pair, as it was recorded.)
    plans = {u: replace(s, rho=0.19) for u, s in converging_fleet(6, 0).items()}
    pairs = [(a, b) for a in plans for b in plans if a < b]
    cfg = replace(BASE, **SHIPPED, others_weight_high=1.0)
    with_search = run_fleet(plans, cfg, FleetSimConfig(duration_s=10.0))
    without = run_fleet(plans, replace(cfg, candidate_search=0), FleetSimConfig(duration_s=10.0))
    sep = min(with_search.pair_min_separation(a, b, True) for a, b in pairs)
    sep0 = min(without.pair_min_separation(a, b, True) for a, b in pairs)
    assert sep >= DELTA > sep0
    for u in plans:
        assert with_search.tube_excess(u) <= -SHIPPED["tube_margin"] + 1e-6


def test_the_high_weighs_further_peers_less_than_its_pair():
    # Six UAS converging on one point, each CA-MPC keeping apart from every further UAS
    # near (avoid_others 16, the circle swap's). Where the high's CA-MPC_2, the pair's
    # last solve, weighs those slacks as much as the pair's, it trades the pair for them
    # and delta is lost; at the default 0.3 the same run separates (README, session 10).
    # Seeds 0-19 separate 19 and 19 times since the search also runs for revisions that
    # meet a further UAS (16 and 18 before, session 15); seed 8 is the one that differs.
    plans = {u: replace(s, rho=0.19) for u, s in converging_fleet(6, 8).items()}
    pairs = [(a, b) for a in plans for b in plans if a < b]
    sep = {}
    for weight in (1.0, ProtocolConfig.others_weight_high):
        settings = {**SHIPPED, "avoid_others": 16, "others_rule": "nearest"}
        cfg = replace(BASE, **settings, others_weight_high=weight)
        run = run_fleet(plans, cfg, FleetSimConfig(duration_s=10.0), CampcConfig.smooth())
        sep[weight] = min(run.pair_min_separation(a, b, True) for a, b in pairs)
    assert ProtocolConfig.others_weight_high == 0.3
    assert sep[0.3] >= DELTA > sep[1.0], sep


def test_further_peers_added_where_the_revision_meets_them_separate_a_converging_fleet():
    # Six UAS converging on one point, up to 16 further peers per CA-MPC. With the
    # nearest 16 in every solve, their greedy faces can outvote the pair's (this seed
    # lost delta so until session 14); adding only those a revision comes within delta
    # of (constraint generation) keeps it, with fewer LP rows and solves in total
    # (README, session 11).
    plans = {u: replace(s, rho=0.19) for u, s in converging_fleet(6, 12).items()}
    pairs = [(a, b) for a in plans for b in plans if a < b]
    sep, stats = {}, {}
    for rule in OTHERS_RULES:
        cfg = replace(BASE, **{**SHIPPED, "avoid_others": 16}, others_rule=rule)
        run = run_fleet(plans, cfg, FleetSimConfig(duration_s=10.0), CampcConfig.smooth())
        sep[rule] = min(run.pair_min_separation(a, b, True) for a, b in pairs)
        stats[rule] = {
            key: sum(a.stats.counts[key] for a in run.agents.values())
            for key in ("others_added", "lp_solves")
        }
    assert sep["violated"] >= DELTA, sep
    assert stats["violated"]["others_added"] > 0 == stats["nearest"]["others_added"], stats
    assert stats["violated"]["lp_solves"] < stats["nearest"]["lp_solves"], stats


def test_a_revision_clear_of_its_pair_but_not_of_a_further_uas_is_not_adopted_alone(
    monkeypatch,
):
    # Six UAS converging on one point. At 0.7 s UAS 1's CA-MPC_1 separates it from UAS 3
    # with zero slack on the policy's decisions, but that revision comes within
    # resolve_delta of a further UAS. "Clear" means clear of every further UAS in the
    # pool too: the candidate search runs (before, the revision was adopted alone and
    # brought the next conflict with it) and the revision adopted alone is clear of all.
    plans = {u: replace(s, rho=0.19) for u, s in converging_fleet(6, 0).items()}
    cfg = replace(BASE, **{**SHIPPED, "avoid_others": 16}, adopt_when_clear=True)
    searched = []
    search = ProtocolAgent._search_candidates

    def spy(self, request, x_plan, d, res, others, now):
        out = search(self, request, x_plan, d, res, others, now)
        searched.append((self.uas_id, request.peer, res, others, out[2]))
        return out

    monkeypatch.setattr(ProtocolAgent, "_search_candidates", spy)
    run = run_fleet(plans, cfg, FleetSimConfig(duration_s=1.0), CampcConfig.smooth())
    entry = next((e for e in searched if e[:2] == (1, 3)), None)
    assert entry is not None, "UAS 1's revision was adopted without a search"
    _, _, first, others, chosen = entry
    further = [o[0] for o in others]
    agent = run.agents[1]
    assert first.zero_slack and np.any(agent._meets(first.states, further, cfg.resolve_delta) >= 0)
    assert chosen.zero_slack and np.all(
        agent._meets(chosen.states, further, cfg.resolve_delta) < 0
    )
    (adoption,) = [a for a in agent.adoptions if a.peer == 3]
    np.testing.assert_array_equal(adoption.mine, chosen.states)
    assert adoption.min_separation >= cfg.resolve_delta


def test_candidate_search_scores_with_the_lp_and_flies_the_smooth_revision(monkeypatch):
    # The smooth CA-MPC (the nodes' smooth_inputs) keeps the LP's optimal slack, so the
    # search can rank its candidates with one LP a side and solve only the chosen one
    # with the smooth CA-MPC. Both ways separate the fleet; scoring with the LP costs
    # fewer LP solves, and what it proposes is the smooth CA-MPC's answer. With the
    # nearest further peers in every solve (session 9); adding them where a revision meets
    # them, the LP's vertex revisions meet more of them and this run costs more solves.
    lp_solves = []
    by_smooth = {}  # id(result states) -> whether the solver had the input objective
    solve = CampcSolver.solve

    def counting(self, *args, **kwargs):
        res = solve(self, *args, **kwargs)
        lp_solves.append(res.lp_solves)
        by_smooth[id(res.states)] = self.config.has_input_objective
        return res

    proposed = []  # per proposal: its revision came from the smooth CA-MPC
    begin = ProtocolAgent.begin_exchange

    def recording(self, *args, **kwargs):
        actions = begin(self, *args, **kwargs)
        proposed.extend(by_smooth[id(p.revised.states)] for p in actions.proposals)
        return actions

    monkeypatch.setattr(CampcSolver, "solve", counting)
    monkeypatch.setattr(ProtocolAgent, "begin_exchange", recording)
    plans = {u: replace(s, rho=0.19) for u, s in converging_fleet(6, 0).items()}
    pairs = [(a, b) for a in plans for b in plans if a < b]
    totals = {}
    for scoring in ("flown", "lp"):
        lp_solves.clear()
        proposed.clear()
        cfg = replace(BASE, **SHIPPED, candidate_scoring=scoring, others_rule="nearest")
        run = run_fleet(plans, cfg, FleetSimConfig(duration_s=10.0), CampcConfig.smooth())
        totals[scoring] = sum(lp_solves)
        assert any("chosen by emulated exchange" in e.detail for _, _, e in run.events)
        assert proposed and all(proposed), scoring
        assert min(run.pair_min_separation(a, b, True) for a, b in pairs) >= DELTA
    assert totals["lp"] < totals["flown"], totals


def test_screening_for_a_low_that_separates_alone_saves_lp_solves(monkeypatch):
    # Four UAS converging on one point (the case study's scale, where the policy's
    # decisions mostly leave slack and a candidate separates alone): with
    # search_alone_first the search screens each decision sequence with one LP and takes
    # the first that separates alone, instead of solving the policy's emulated exchange
    # first. Both separate; screening needs fewer LP solves (30 against 43; 30 against
    # 72 before session 15, when a revision clear of its pair but not of a further UAS
    # was adopted without a search), and no screening solve is ever flown (each
    # revision flown is a full smooth solve).
    screened = []  # the states of the screening solves that stopped early (kept alive)
    solve = CampcSolver.solve

    def recording(self, *args, **kwargs):
        res = solve(self, *args, **kwargs)
        if kwargs.get("screen", args[6] if len(args) > 6 else False) and not res.zero_slack:
            screened.append(res.states)
        return res

    monkeypatch.setattr(CampcSolver, "solve", recording)
    plans = {u: replace(s, rho=0.19) for u, s in converging_fleet(4, 1).items()}
    pairs = [(a, b) for a in plans for b in plans if a < b]
    lp_solves = {}
    for alone in (False, True):
        screened.clear()
        cfg = replace(BASE, **SHIPPED, adopt_when_clear=True, search_alone_first=alone)
        run = run_fleet(plans, cfg, FleetSimConfig(duration_s=10.0), CampcConfig.smooth())
        lp_solves[alone] = sum(a.stats.counts["lp_solves"] for a in run.agents.values())
        assert min(run.pair_min_separation(a, b, True) for a, b in pairs) >= DELTA
        labels = [e.detail for _, _, e in run.events if e.code is EventCode.DECISIONS]
        assert any("separates alone" in d for d in labels) == alone
        assert bool(screened) == alone
        flown = [a.mine for a in run.adoptions()]
        assert flown and not any(x is y for x in flown for y in screened)
        for u in plans:
            assert run.tube_excess(u) <= -SHIPPED["tube_margin"] + 1e-6
    assert lp_solves[True] < lp_solves[False], lp_solves


@pytest.mark.parametrize("latency", [0.0, 0.02])
def test_headon_pair_flies_separated_and_in_tubes(latency):
    run = run_fleet(headon(), BASE, FleetSimConfig(duration_s=11.0, latency_s=latency))
    codes = _codes(run)
    assert codes.count(EventCode.PROPOSAL_SENT) >= 1
    assert EventCode.EXCHANGE_TIMEOUT not in codes
    _assert_safe(run, (1, 2))
    assert run.adoptions()


def test_lost_outcomes_time_out_and_still_separate():
    run = run_fleet(
        headon(), BASE, FleetSimConfig(duration_s=11.0, drop=lambda kind, m: kind == "outcome")
    )
    codes = _codes(run)
    assert codes.count(EventCode.EXCHANGE_TIMEOUT) == codes.count(EventCode.PROPOSAL_SENT) >= 1
    _assert_safe(run, (1, 2))


def test_service_down_falls_back_and_still_separates():
    run = run_fleet(headon(), BASE, FleetSimConfig(duration_s=11.0, service_up=lambda t: False))
    codes = _codes(run)
    assert codes.count(EventCode.FALLBACK_POLICY) == codes.count(EventCode.PROPOSAL_SENT) >= 1
    assert EventCode.DECISIONS not in codes
    _assert_safe(run, (1, 2))


@pytest.mark.parametrize("seed", [0, 1])
def test_three_uas_conflict_resolved_pairwise_and_rechecked(seed):
    run = run_fleet(converging_fleet(3, seed), BASE, FleetSimConfig(duration_s=10.0))
    _assert_safe(run, (1, 2, 3))
    # Several pairs were resolved, one exchange per low at a time.
    pairs = {(u, e.peer) for _, u, e in run.events if e.code is EventCode.PROPOSAL_SENT}
    assert len(pairs) >= 2


def test_four_uas_order_is_deterministic_one_exchange_at_a_time_failures_reported():
    # Four UAS through one point with greedy decisions: the pairwise order may leave a pair
    # unseparated (measured in benchmarks/bench_protocol.py; MILP decisions separate these
    # cases); what the protocol guarantees is checked here.
    cfg = FleetSimConfig(duration_s=10.0)
    run = run_fleet(converging_fleet(4), BASE, cfg)
    pending: dict[int, int] = {}
    for _, u, e in run.events:
        if e.code is EventCode.PROPOSAL_SENT:
            assert u not in pending, f"UAS {u} started a second exchange"
            pending[u] = e.peer
        elif (
            u in pending
            and e.peer == pending[u]
            and e.code
            in (
                EventCode.RESOLVED,
                EventCode.RESOLUTION_FAILED,
                EventCode.EXCHANGE_REJECTED,
                EventCode.EXCHANGE_TIMEOUT,
            )
        ):
            del pending[u]
    for a in range(1, 5):
        assert run.tube_excess(a) <= 1e-6
        for b in range(a + 1, 5):
            if run.pair_min_separation(a, b) < DELTA:  # every shortfall was reported
                assert any(
                    e.code is EventCode.RESOLUTION_FAILED and {u, e.peer} == {a, b}
                    for _, u, e in run.events
                )
    again = run_fleet(converging_fleet(4), BASE, cfg)
    assert [(t, u, e.code, e.peer) for t, u, e in again.events] == [
        (t, u, e.code, e.peer) for t, u, e in run.events
    ]
