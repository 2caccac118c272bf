"""The protocol flown by in-process fleets (no ROS): what is flown stays separated and in tubes.

A fleet of six or more UAS converging on one point is chaotic: which seed keeps delta
changes with the last bits of floating-point arithmetic (``./l2f bench arithmetic_paths``
counts the verdicts that flip between two rounding paths). So a test that compares two
settings compares them over :data:`SEEDS` as a rate with a margin, and states the rates
measured over seeds 0-19 (``./l2f bench arithmetic_paths --cases comparisons --seeds 20``,
default and narrowed arithmetic); a test on one seed asserts only what holds on every seed
(tubes, reports, message order). ``./l2f test`` reruns this module on the narrowed path.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest

from l2f_core.min_jerk import rest_to_rest
from l2f_deconflict.campc import CampcConfig, CampcSolver
from l2f_deconflict.protocol import (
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

pytestmark = pytest.mark.fleet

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

SEEDS = tuple(range(6))
"""The converging fleets a rate is measured over."""


@dataclass(frozen=True)
class Flight:
    """What one converging fleet flew: the figures the rate tests compare."""

    min_separation: float
    """Smallest pairwise inf-norm distance, between samples too [m]."""
    max_tube_excess: float
    """Largest ``|p - plan p|_inf - rho`` of any UAS at any step [m]."""
    lp_solves: int
    """LP solves of every agent together."""
    others_added: int
    """Further peers added to a CA-MPC because a revision met them, every agent together."""

    @property
    def separated(self) -> bool:
        return self.min_separation >= DELTA


_FLIGHTS: dict[tuple, Flight] = {}


def _fly(n: int, seed: int, smooth: bool, **settings) -> Flight:
    """``converging_fleet(n, seed)`` with rho 0.19 m flown 10 s with ``settings`` (cached)."""
    key = (n, seed, smooth, tuple(sorted(settings.items())))
    if key not in _FLIGHTS:
        plans = {u: replace(s, rho=0.19) for u, s in converging_fleet(n, seed).items()}
        ids = sorted(plans)
        run = run_fleet(
            plans,
            replace(BASE, **settings),
            FleetSimConfig(duration_s=10.0),
            CampcConfig.smooth() if smooth else None,
        )
        agents = run.agents.values()
        _FLIGHTS[key] = Flight(
            min(run.pair_min_separation(a, b, True) for a in ids for b in ids if a < b),
            max(run.tube_excess(u) for u in ids),
            sum(a.stats.counts["lp_solves"] for a in agents),
            sum(a.stats.counts["others_added"] for a in agents),
        )
    return _FLIGHTS[key]


def _over_seeds(n: int, smooth: bool, **settings) -> list[Flight]:
    return [_fly(n, seed, smooth, **settings) for seed in SEEDS]


def _separated(flights: list[Flight]) -> int:
    return sum(f.separated for f in flights)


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


def test_candidate_search_separates_converging_fleets_far_more_often():
    # Six UAS converging on one point: with the policy's decisions only, greedy keeps
    # proposing faces the pair cannot fly (failed exchanges cycle after cycle); the
    # emulated candidate search separates nearly every fleet along the whole trajectory.
    # Seeds 0-19: 20/20 and 18/20 with the search, 3/20 and 3/20 without (default and
    # narrowed arithmetic).
    cfg = {**SHIPPED, "others_weight_high": 1.0}
    with_search = _over_seeds(6, False, **cfg)
    without = _over_seeds(6, False, **{**cfg, "candidate_search": 0})
    n = len(SEEDS)
    assert _separated(with_search) >= n - 2 > n // 2 > _separated(without)
    for flight in with_search + without:  # every revision flown stays in the shrunk tube
        assert flight.max_tube_excess <= -SHIPPED["tube_margin"] + 1e-6


def test_further_peers_added_where_the_revision_meets_them_separate_with_fewer_solves():
    # Six UAS converging on one point, up to 16 further peers per CA-MPC. Adding only the
    # further peers a revision comes within delta of (constraint generation, "violated")
    # keeps delta as often as taking the nearest 16 into every solve, with fewer LP rows
    # and solves. Seeds 0-19: "violated" 20/20 and 20/20 with 3209 and 3409 LP solves,
    # "nearest" 19/20 and 18/20 with 5757 and 5718 (default and narrowed arithmetic).
    wide = {**SHIPPED, "avoid_others": 16}
    violated = _over_seeds(6, True, **wide, others_rule="violated")
    nearest = _over_seeds(6, True, **wide, others_rule="nearest")
    assert _separated(violated) >= len(SEEDS) - 1
    assert _separated(nearest) >= len(SEEDS) - 2
    assert sum(f.others_added for f in violated) > 0
    assert all(f.others_added == 0 for f in nearest)  # "nearest" never adds, on every seed
    solves = {rule: sum(f.lp_solves for f in flights) for rule, flights in
              (("violated", violated), ("nearest", nearest))}  # fmt: skip
    assert solves["violated"] < 0.8 * solves["nearest"], solves


def test_a_revision_that_meets_a_further_uas_is_not_adopted_alone(monkeypatch):
    # Six UAS converging on one point, the first second of each flight. CA-MPC_1 can
    # separate the low from its pair with zero slack on the policy's decisions while that
    # revision comes within resolve_delta of a further UAS of its pool. "Clear" means
    # clear of every further UAS too: the candidate search runs, and a revision it picks
    # with zero slack (one the low may adopt alone) is clear of all of them, on every seed.
    cfg = replace(BASE, **{**SHIPPED, "avoid_others": 16}, adopt_when_clear=True)
    searched = []
    search = ProtocolAgent._search_candidates

    def spy(self, request, x_plan, d, res, others, now):
        out = search(self, request, x_plan, d, res, others, now)
        searched.append((self.uas_id, res, others, out[2]))
        return out

    monkeypatch.setattr(ProtocolAgent, "_search_candidates", spy)
    met = 0
    for seed in SEEDS[:4]:
        searched.clear()
        plans = {u: replace(s, rho=0.19) for u, s in converging_fleet(6, seed).items()}
        run = run_fleet(plans, cfg, FleetSimConfig(duration_s=1.0), CampcConfig.smooth())
        for uas, first, others, chosen in searched:
            further = [o[0] for o in others]
            meets = run.agents[uas]._meets
            limit = cfg.resolve_delta
            if not (first.zero_slack and np.any(meets(first.states, further, limit) >= 0)):
                continue
            met += 1
            if chosen.zero_slack:
                assert np.all(meets(chosen.states, further, limit) < 0), seed
    assert met > 0, "no revision met a further UAS: the test is vacuous"


def test_candidate_search_scored_with_the_lp_flies_the_smooth_revision(monkeypatch):
    # The smooth CA-MPC (the nodes' smooth_inputs) keeps the LP's optimal slack, so the
    # search can rank its candidates with one LP a side (candidate_scoring "lp") and solve
    # only the chosen one with the smooth CA-MPC: what it proposes is always the smooth
    # CA-MPC's answer. Scoring with the LP is not cheaper at this density: seeds 0-19 cost
    # 4553 and 4346 LP solves against 4001 and 5193 scoring every candidate smooth
    # ("flown", the shipped setting) and separate 17/20 and 18/20 against 20/20 and 19/20
    # (default and narrowed arithmetic), so only the mechanism is asserted here.
    by_smooth = {}  # id(result states) -> whether the solver had the input objective
    solve = CampcSolver.solve

    def recording_solve(self, *args, **kwargs):
        res = solve(self, *args, **kwargs)
        by_smooth[id(res.states)] = self.config.has_input_objective
        return res

    proposed = []  # per proposal: its revision came from the smooth CA-MPC
    begin = ProtocolAgent.begin_exchange

    def recording(self, *args, **kwargs):
        actions = begin(self, *args, **kwargs)
        proposed.extend(by_smooth[id(p.revised.states)] for p in actions.proposals)
        return actions

    monkeypatch.setattr(CampcSolver, "solve", recording_solve)
    monkeypatch.setattr(ProtocolAgent, "begin_exchange", recording)
    cfg = replace(BASE, **SHIPPED, candidate_scoring="lp", others_rule="nearest")
    for seed in SEEDS[:2]:
        proposed.clear()
        plans = {u: replace(s, rho=0.19) for u, s in converging_fleet(6, seed).items()}
        run = run_fleet(plans, cfg, FleetSimConfig(duration_s=10.0), CampcConfig.smooth())
        assert any("chosen by emulated exchange" in e.detail for _, _, e in run.events)
        assert proposed and all(proposed), seed


def test_screening_for_a_low_that_separates_alone_saves_lp_solves(monkeypatch):
    # Four UAS converging on one point (the case study's scale, where the policy's
    # decisions mostly leave slack and a candidate separates alone): with
    # search_alone_first the search screens each decision sequence with one LP and takes
    # the first that separates alone, instead of solving the policy's emulated exchange
    # first. Seeds 0-19 separate 20/20 either way on both arithmetic paths, screening with
    # 710 LP solves against 993; no screening solve is ever flown (each revision flown is
    # a full smooth solve).
    screened = []  # the states of the screening solves that stopped early (kept alive)
    solve = CampcSolver.solve

    def recording(self, *args, **kwargs):
        res = solve(self, *args, **kwargs)
        if kwargs.get("screen", args[6] if len(args) > 6 else False) and not res.zero_slack:
            screened.append(res.states)
        return res

    monkeypatch.setattr(CampcSolver, "solve", recording)
    lp_solves = {False: 0, True: 0}
    separated = {False: 0, True: 0}
    for seed in SEEDS:
        plans = {u: replace(s, rho=0.19) for u, s in converging_fleet(4, seed).items()}
        pairs = [(a, b) for a in plans for b in plans if a < b]
        for alone in (False, True):
            screened.clear()
            cfg = replace(BASE, **SHIPPED, adopt_when_clear=True, search_alone_first=alone)
            run = run_fleet(plans, cfg, FleetSimConfig(duration_s=10.0), CampcConfig.smooth())
            lp_solves[alone] += sum(a.stats.counts["lp_solves"] for a in run.agents.values())
            separated[alone] += min(run.pair_min_separation(a, b, True) for a, b in pairs) >= DELTA
            labels = [e.detail for _, _, e in run.events if e.code is EventCode.DECISIONS]
            if not alone:
                assert not any("separates alone" in d for d in labels) and not screened
            flown = [a.mine for a in run.adoptions()]
            assert flown and not any(x is y for x in flown for y in screened)
            for u in plans:
                assert run.tube_excess(u) <= -SHIPPED["tube_margin"] + 1e-6
    assert separated[True] >= len(SEEDS) - 1 and separated[False] >= len(SEEDS) - 1, separated
    assert lp_solves[True] < 0.9 * lp_solves[False], lp_solves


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


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_three_uas_resolved_pairwise_in_tubes_and_every_shortfall_reported(seed):
    # The paper's protocol (no margins, no search) on three UAS converging on one point
    # keeps delta on 11 of seeds 0-19; what holds on every seed: the tubes, several pairs
    # resolved one exchange per low at a time, and every pair closer than delta reported.
    run = run_fleet(converging_fleet(3, seed), BASE, FleetSimConfig(duration_s=10.0))
    pairs = {(u, e.peer) for _, u, e in run.events if e.code is EventCode.PROPOSAL_SENT}
    assert len(pairs) >= 2
    for a in (1, 2, 3):
        assert run.tube_excess(a) <= 1e-6
        for b in range(a + 1, 4):
            if run.pair_min_separation(a, b) < DELTA:
                assert any(
                    e.code is EventCode.RESOLUTION_FAILED and {u, e.peer} == {a, b}
                    for _, u, e in run.events
                ), (a, b)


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
