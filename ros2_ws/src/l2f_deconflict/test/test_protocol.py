"""The pairwise protocol of Algorithm 1 as a state machine (no ROS): roles, exchange, faults."""

from __future__ import annotations

import dataclasses
import types

import numpy as np
import pytest

from l2f_core.geometry import continuous_separation
from l2f_core.min_jerk import evaluate_quintic, quintic_coefficients, rest_to_rest
from l2f_core.model import DoubleIntegrator
from l2f_deconflict.lookahead import yields_to
from l2f_deconflict.protocol import (
    EventCode,
    IntendedTrajectory,
    Level,
    LookAheadData,
    OutcomeCode,
    PlanGrid,
    ProtocolAgent,
    ProtocolConfig,
    Source,
    grid_index,
    min_separation,
    on_grid,
    return_blend,
)
from l2f_deconflict.registry import make_policy

DT = 0.1
DELTA = 0.1
T0 = (3.037, 3.371)  # plan starts off the common grid, and different for the two UAS


def _headon(rho=(0.06, 0.07)):
    """The head-on pair of tests/system/test_dds_graph.py, as (t0, states, rho) per UAS."""
    p1, v1 = rest_to_rest([0.0, 0.0, 1.0], [2.0, 0.02, 1.0], 6.0, DT)
    p2, v2 = rest_to_rest([2.0, 0.0, 1.0], [0.0, -0.02, 1.0], 6.0, DT)
    return {1: (T0[0], np.hstack([p1, v1]), rho[0]), 2: (T0[1], np.hstack([p2, v2]), rho[1])}


def _agents(priorities=(1, 2), rho=(0.06, 0.07), **overrides):
    plans = _headon(rho)
    out = {}
    for uid, prio in zip((1, 2), priorities):
        cfg = ProtocolConfig(uas_id=uid, priority=prio, delta=DELTA, **overrides)
        out[uid] = ProtocolAgent(cfg, epoch=100 + uid)
        t0, states, rho = plans[uid]
        out[uid].set_plan(t0, DT, states, rho)
    return out


def _share(agents, now):
    las = {u: a.lookahead(now) for u, a in agents.items()}
    for u, a in agents.items():
        for v, la in las.items():
            if v != u:
                a.on_lookahead(la, now)
    return las


def _codes(actions):
    return [e.code for e in actions.events]


def _propose(agents, low, now, policy="greedy"):
    """Cycle of the low UAS at ``now``: request, service decisions, proposal."""
    req = agents[low].conflict_request(now)
    assert req is not None
    d = make_policy(policy, DoubleIntegrator(dt=DT)).decide(req.case)
    acts = agents[low].begin_exchange(req, d, policy, now)
    assert len(acts.proposals) == 1
    return req, acts.proposals[0]


NOW = 5.63  # ~1 s before the meeting enters the window's end: a conflict is in view


def test_priority_rule_is_antisymmetric_and_total():
    rng = np.random.default_rng(3)
    for _ in range(500):
        a, b = rng.integers(-3, 4, size=2)
        i, j = rng.choice(np.arange(1, 50), size=2, replace=False)
        assert yields_to(a, i, b, j) != yields_to(b, j, a, i)
    with pytest.raises(ValueError, match="uas_id 4"):
        yields_to(1, 4, 2, 4)


@pytest.mark.parametrize("priorities, low", [((1, 2), 1), ((7, 2), 2), ((3, 3), 1)])
def test_only_the_lower_priority_uas_starts_an_exchange(priorities, low):
    agents = _agents(priorities)
    _share(agents, NOW)
    high = 3 - low
    assert agents[high].conflict_request(NOW) is None
    req = agents[low].conflict_request(NOW)
    assert req is not None and req.peer == high
    assert req.min_gap < DELTA
    # Both evaluate the same rule on the priorities carried in the look-aheads.
    pa, pb = priorities[low - 1], priorities[high - 1]
    assert yields_to(pa, low, pb, high) and not yields_to(pb, high, pa, low)


def test_plan_is_resampled_onto_the_common_grid_exactly_enough():
    t0 = 3.037
    c = quintic_coefficients(
        np.zeros(3), np.zeros(3), np.zeros(3), [2.0, 0.02, 1.0], np.zeros(3), np.zeros(3), 6.0
    )
    p, v, _ = evaluate_quintic(c, np.arange(61) * DT)
    grid = PlanGrid(t0, DT, np.hstack([p, v]), 0.06, DT)
    assert grid.k_lo == 31 and on_grid(grid.k_lo * DT, DT) == 31
    ks = np.arange(grid.k_lo, grid.k_hi + 1)
    p_true, v_true, _ = evaluate_quintic(c, np.clip(ks * DT - t0, 0.0, 6.0))
    assert np.max(np.abs(grid.at_steps(ks)[:, 0:3] - p_true)) < 2e-5  # Hermite vs closed form
    assert np.max(np.abs(grid.at_steps(ks)[:, 3:6] - v_true)) < 2e-4
    before = grid.at_steps(np.array([0, grid.k_hi + 5]))
    np.testing.assert_allclose(before[:, 3:6], 0.0)  # hover outside the plan
    with pytest.raises(ValueError, match="non-finite"):
        PlanGrid(t0, DT, np.full((5, 6), np.nan), 0.06, DT)


def test_full_exchange_both_adopt_at_apply_at_separated_and_in_tubes():
    agents = _agents()
    model = DoubleIntegrator(dt=DT)
    _share(agents, NOW)
    req, prop = _propose(agents, 1, NOW)
    assert prop.apply_at == pytest.approx((grid_index(NOW, DT) + 2) * DT)
    assert prop.needs_peer and prop.slack > 0.0  # the low alone cannot make 0.1 m here
    answer = agents[2].on_proposal(prop, NOW + 0.01)
    assert len(answer.outcomes) == 1
    out = answer.outcomes[0]
    assert out.exchange_id == prop.exchange_id and out.apply_at == prop.apply_at
    assert out.outcome in (OutcomeCode.REVISED, OutcomeCode.JOINT)
    done = agents[1].on_outcome(out, NOW + 0.02)
    assert EventCode.RESOLVED in _codes(done)

    k_a = req.first_step
    ks = np.arange(k_a, k_a + 41)
    x1 = agents[1].intended.at_steps(ks)
    x2 = agents[2].intended.at_steps(ks)
    np.testing.assert_array_equal(x1, prop.revised.states)
    np.testing.assert_array_equal(x2, out.revised.states)
    # Separated by >= delta at every step, in the model: the states are ZOH trajectories.
    assert min_separation(x1, x2) >= DELTA
    for x in (x1, x2):
        np.testing.assert_allclose(model.replay_plan(x), x, atol=1e-12)
        assert np.all(np.abs(x[:, 3:6]) <= 2.0 + 1e-9)
    for uid, x in ((1, x1), (2, x2)):
        plan = agents[uid].intended.plan
        excess = np.max(np.abs(x[:, 0:3] - plan.at_steps(ks)[:, 0:3])) - plan.rho
        assert excess <= 1e-6
    # Setpoints switch at apply_at, not before: the old intention is flown until then.
    before = agents[1].setpoint(prop.apply_at - 0.05)
    old = ProtocolAgent(agents[1].config)
    old.set_plan(T0[0], DT, _headon()[1][1], 0.06)
    np.testing.assert_allclose(before.position, old.setpoint(prop.apply_at - 0.05).position)
    at = agents[1].setpoint(prop.apply_at)
    np.testing.assert_allclose(at.position, x1[0, 0:3], atol=1e-12)
    np.testing.assert_allclose(at.acceleration, (x1[1, 3:6] - x1[0, 3:6]) / DT, atol=1e-9)
    # Both advertise the revision from then on.
    assert agents[1].lookahead(prop.apply_at).source is Source.REVISED
    assert agents[2].lookahead(prop.apply_at).source is Source.REVISED


@pytest.mark.parametrize("adopt_when_clear", [False, True])
def test_a_low_that_separates_alone_adopts_and_notifies_without_waiting(adopt_when_clear):
    # Algorithm 1: a zero-slack CA-MPC_1 is done, the high keeps its trajectory. With
    # adopt_when_clear the low adopts at once and sends its proposal as a notice, which
    # the high holds as the low's look-ahead and does not answer; without, it proposes
    # (needs_peer False) and waits for the high's outcome.
    plans = _headon()
    agents = {}
    for uid, rho in ((1, 0.3), (2, 0.07)):  # a tube wide enough for the low alone
        cfg = ProtocolConfig(
            uas_id=uid, priority=uid, delta=DELTA, adopt_when_clear=adopt_when_clear
        )
        agents[uid] = ProtocolAgent(cfg, epoch=100 + uid)
        agents[uid].set_plan(plans[uid][0], DT, plans[uid][1], rho)
    _share(agents, NOW)
    req = agents[1].conflict_request(NOW)
    d = make_policy("greedy", DoubleIntegrator(dt=DT)).decide(req.case)
    acts = agents[1].begin_exchange(req, d, "greedy", NOW)
    (prop,) = acts.proposals
    assert not prop.needs_peer and prop.slack == 0.0 and prop.to_uas == 2
    if not adopt_when_clear:
        assert not prop.adopted and not acts.adoptions and agents[1].busy
        return
    assert prop.adopted and not agents[1].busy
    (a,) = acts.adoptions
    assert a.role == "low" and a.outcome is OutcomeCode.KEPT_PLAN and a.peer == 2
    assert a.exchange_id == prop.exchange_id
    np.testing.assert_array_equal(prop.revised.states, a.mine)
    assert EventCode.RESOLVED in _codes(acts)
    ks = np.arange(req.first_step, req.first_step + 41)
    np.testing.assert_array_equal(agents[1].intended.at_steps(ks), a.mine)
    assert min_separation(a.mine, agents[2].intended.at_steps(ks)) >= DELTA
    # The high: no outcome, its trajectory kept, the revision held as UAS 1's look-ahead.
    assert agents[2].peer_lookahead(1).source is Source.PLAN
    noted = agents[2].on_proposal(prop, NOW + 0.01)
    assert not noted.outcomes and not noted.adoptions and not agents[2].busy
    (ev,) = noted.events
    assert ev.code is EventCode.ADOPTION_NOTED and ev.value >= DELTA
    held = agents[2].peer_lookahead(1)
    assert held.source is Source.REVISED and held.t0 == prop.apply_at
    np.testing.assert_array_equal(held.states, a.mine)
    assert _codes(agents[2].on_proposal(prop, NOW + 0.02)) == [EventCode.DUPLICATE]
    assert agents[2].lookahead(NOW).source is Source.PLAN  # the high flies its plan
    # The high's next look-ahead shows no conflict left, before and after apply_at.
    for t in (NOW + 0.1, NOW + 0.3):
        _share(agents, t)
        assert agents[1].conflict_request(t) is None


def test_an_adoption_notice_that_does_not_yield_is_ignored_with_no_answer():
    agents = _agents(priorities=(1, 2), adopt_when_clear=True)
    _share(agents, NOW)
    req, prop = _propose(agents, 1, NOW)
    before = agents[1].peer_lookahead(2)
    # UAS 2 (higher priority) sends UAS 1 a notice as if it yielded: refused, unanswered.
    revised = dataclasses.replace(prop.revised, uas_id=2, priority=2)
    wrong = dataclasses.replace(prop, from_uas=2, to_uas=1, adopted=True, revised=revised)
    acts = agents[1].on_proposal(wrong, NOW + 0.01)
    assert _codes(acts) == [EventCode.BAD_INPUT] and not acts.outcomes
    assert "does not yield" in acts.events[0].detail
    assert agents[1].peer_lookahead(2) is before


@pytest.mark.parametrize("dv", [0.0, 0.2, -0.2])
def test_revision_end_blends_back_to_the_plan_without_straying_from_it(dv):
    p, v = rest_to_rest([0.0, 0.0, 1.0], [2.0, 0.0, 1.0], 6.0, DT)
    plan = PlanGrid(0.0, DT, np.hstack([p, v]), 0.1, DT)
    intended = IntendedTrajectory(plan)
    ks = np.arange(10, 51)
    revised = plan.at_steps(ks)
    revised[:, 1] += 0.06 * np.linspace(0.0, 1.0, ks.size)  # ends 6 cm off the plan ...
    revised[:, 4] += dv  # ... drifting away from it, towards it or neither
    intended.adopt(10, revised)
    after = np.arange(50, 63)
    x, ref = intended.at_steps(after), plan.at_steps(after)
    off = np.max(np.abs(x[:, 0:3] - ref[:, 0:3]), axis=1)
    assert off[0] == pytest.approx(0.06)
    assert np.all(off <= plan.rho + 1e-9)  # the return stays in the tube
    assert np.all(np.diff(off[2:]) <= 1e-9)  # and, past any overshoot, only comes back
    np.testing.assert_allclose(x[-3:], ref[-3:], atol=1e-12)  # back on the plan
    assert np.max(np.abs(np.diff(x[:, 1]))) < 0.03  # no step back: at most 3 cm a step
    assert intended.revised_until > 50  # look-aheads over the return are revisions


def test_a_commitment_holds_its_last_position_and_a_delayed_plan_is_the_same_path_later():
    p, v = rest_to_rest([0.0, 0.0, 1.0], [2.0, 0.0, 1.0], 6.0, DT)
    plan = PlanGrid(0.0, DT, np.hstack([p, v]), 0.1, DT)
    intended = IntendedTrajectory(plan)
    ks = np.arange(10, 51)
    stopped = plan.at_steps(ks)
    stopped[-5:] = stopped[-5]
    stopped[-5:, 3:6] = 0.0
    intended.commit(10, stopped)
    np.testing.assert_array_equal(intended.at_steps(ks), stopped)
    after = intended.at_steps(np.arange(51, 80))  # hovers there, whatever the plan does
    assert np.array_equal(after, np.tile(stopped[-1], (29, 1)))
    np.testing.assert_array_equal(
        intended.at_steps(np.arange(0, 10)), plan.at_steps(np.arange(0, 10))
    )
    assert intended.revised_until == 50
    late = plan.delayed(7)
    np.testing.assert_array_equal(late.at_steps(ks + 7), plan.at_steps(ks))
    assert late.rho == plan.rho and plan.k_lo == 0  # the original is untouched
    with pytest.raises(ValueError, match="steps"):
        plan.delayed(-1)


def test_return_blend_is_a_jump_when_every_blend_would_stray():
    base = np.zeros((11, 6))
    last = np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0])
    blend = return_blend(last, base, DT)
    assert blend.shape == (9, 6) and np.all(np.diff(blend[:, 0]) < 0)  # monotone return
    away = np.array([0.1, 0.0, 0.0, 5.0, 0.0, 0.0])  # moving fast away from the base
    assert return_blend(away, base, DT, limit=0.15).shape == (0, 6)
    slow = np.array([0.1, 0.0, 0.0, 0.2, 0.0, 0.0])
    assert return_blend(slow, base, DT).shape[0] < 9  # shortened: 0.1 m is the bound
    assert return_blend(slow, base, DT, limit=0.15).shape[0] == 9  # the tube allows it all


def test_duplicates_stale_and_misaddressed_messages_are_never_applied():
    agents = _agents()
    _share(agents, NOW)
    _, prop = _propose(agents, 1, NOW)
    out = agents[2].on_proposal(prop, NOW + 0.01).outcomes[0]
    n_high = len(agents[2].adoptions)

    # Duplicate proposal: the same answer again (its outcome may have been lost), no
    # second solve, no second adoption; after apply_at no answer at all.
    dup = agents[2].on_proposal(prop, NOW + 0.02)
    assert len(dup.outcomes) == 1 and dup.outcomes[0] is out
    assert _codes(dup) == [EventCode.REPEAT_ANSWERED]
    assert len(agents[2].adoptions) == n_high
    late = agents[2].on_proposal(prop, prop.apply_at + 0.01)
    assert late.outcomes == () and EventCode.DUPLICATE in _codes(late)
    assert len(agents[2].adoptions) == n_high

    # Misaddressed: a proposal for UAS 3 and an outcome for UAS 3 are ignored.
    other = dataclasses.replace(prop, to_uas=3, exchange_id=prop.exchange_id + 7)
    assert agents[2].on_proposal(other, NOW + 0.02) == type(dup)()
    assert agents[2].stats["proposal_misaddressed"] == 1
    assert agents[1].on_outcome(dataclasses.replace(out, to_uas=3), NOW + 0.02).adoptions == ()

    # An outcome for another exchange id is stale; the right one is applied once only.
    wrong = dataclasses.replace(out, exchange_id=out.exchange_id + 1)
    assert EventCode.STALE in _codes(agents[1].on_outcome(wrong, NOW + 0.02))
    assert agents[1].busy and agents[1].adoptions == []
    assert len(agents[1].on_outcome(out, NOW + 0.03).adoptions) == 1
    again = agents[1].on_outcome(out, NOW + 0.04)
    assert again.adoptions == () and EventCode.DUPLICATE in _codes(again)
    assert len(agents[1].adoptions) == 1

    # A proposal built on a look-ahead older than the high's latest change, whose revision
    # does not clear the high's current trajectory, is rejected; the outcome carries the
    # high's current look-ahead for the retry.
    ks = np.arange(on_grid(prop.apply_at, DT), on_grid(prop.apply_at, DT) + 41)
    current = agents[2].intended.at_steps(ks)
    onto = dataclasses.replace(prop.revised, states=current)  # on top of the high
    replay = dataclasses.replace(prop, exchange_id=prop.exchange_id + 100, revised=onto)
    rej = agents[2].on_proposal(replay, NOW + 0.05).outcomes[0]
    assert rej.outcome is OutcomeCode.REJECTED
    assert agents[2].stats["proposal_stale"] == 1 and len(agents[2].adoptions) == n_high
    assert rej.revised.uas_id == 2 and rej.revised.sequence == agents[2].sequence
    k0 = on_grid(rej.revised.t0, DT)
    np.testing.assert_allclose(
        rej.revised.states, agents[2].intended.at_steps(np.arange(k0, k0 + 41))
    )


def _stale_setup():
    """UAS 1's proposal, built before UAS 2 took a new intention (the same plan again, as
    after a revision with a third UAS): stale."""
    agents = _agents()
    _share(agents, NOW)
    req, prop = _propose(agents, 1, NOW)
    t0, states, rho = _headon()[2]
    agents[2].set_plan(t0, DT, states, rho)
    return agents, req, prop, NOW


def test_a_stale_rejection_hands_the_low_the_current_look_ahead_for_its_retry():
    agents, _, prop, later = _stale_setup()
    out = agents[2].on_proposal(prop, later + 0.01).outcomes[0]
    assert out.outcome is OutcomeCode.REJECTED and out.revised is not None
    # Every number in it is one the receiver accepts (msg_to_outcome refuses NaN).
    assert not np.isnan(out.slack) and not np.isnan(out.min_separation)
    assert EventCode.EXCHANGE_REJECTED in _codes(agents[1].on_outcome(out, later + 0.02))
    # The retry, at once, is built on the attached look-ahead and is not stale.
    retry_req = agents[1].conflict_request(later + 0.02, peer=2)
    assert retry_req is not None
    assert retry_req.high.sequence == out.revised.sequence
    d = make_policy("greedy", DoubleIntegrator(dt=DT)).decide(retry_req.case)
    retry = agents[1].begin_exchange(retry_req, d, "greedy", later + 0.02).proposals[0]
    answer = agents[2].on_proposal(retry, later + 0.03).outcomes[0]
    assert answer.outcome is not OutcomeCode.REJECTED
    assert agents[2].stats["proposal_stale"] == 1


def test_late_proposal_and_wrong_priority_are_rejected():
    agents = _agents()
    _share(agents, NOW)
    _, prop = _propose(agents, 1, NOW)
    late = agents[2].on_proposal(prop, prop.apply_at + 0.01)
    assert late.outcomes[0].outcome is OutcomeCode.REJECTED
    assert agents[2].adoptions == []
    # UAS 2 claiming to yield while its priority says otherwise.
    agents = _agents((5, 2))
    _share(agents, NOW)
    _, prop = _propose(agents, 2, NOW)
    forged = dataclasses.replace(
        prop,
        exchange_id=prop.exchange_id + 1,
        revised=dataclasses.replace(prop.revised, priority=9),
    )
    rej = agents[1].on_proposal(forged, NOW + 0.01)
    assert rej.outcomes[0].outcome is OutcomeCode.REJECTED and agents[1].adoptions == []


def test_rejected_exchange_adopts_nothing_and_retries():
    agents = _agents()
    _share(agents, NOW)
    _, prop = _propose(agents, 1, NOW)
    out = agents[2].on_proposal(prop, prop.apply_at + 0.01).outcomes[0]  # too late: REJECTED
    acts = agents[1].on_outcome(out, NOW + 0.02)
    assert EventCode.EXCHANGE_REJECTED in _codes(acts)
    assert not agents[1].busy and agents[1].adoptions == []
    _share(agents, NOW + 0.1)
    assert agents[1].conflict_request(NOW + 0.1) is not None


def test_exchange_timeout_resolves_alone_with_the_campc1_revision():
    agents = _agents()
    _share(agents, NOW)
    req, prop = _propose(agents, 1, NOW)
    assert agents[1].tick(prop.apply_at - 0.05).adoptions == ()  # still waiting
    acts = agents[1].tick(prop.apply_at + 0.01)
    assert EventCode.EXCHANGE_TIMEOUT in _codes(acts)
    (adoption,) = acts.adoptions
    assert adoption.timed_out and not agents[1].busy
    ks = np.arange(req.first_step, req.first_step + 41)
    np.testing.assert_array_equal(agents[1].intended.at_steps(ks), prop.revised.states)
    # Solved against the peer's last look-ahead with the full delta: its slack is what
    # the proposal reported, computed against exactly those states.
    np.testing.assert_array_equal(adoption.theirs, req.high.states)
    # The outcome, if it ever comes, is then late and changes nothing.
    out = agents[2].on_proposal(prop, NOW + 0.01).outcomes[0]
    assert agents[1].on_outcome(out, prop.apply_at + 0.05).adoptions == ()


def test_a_lost_outcome_is_recovered_by_repeating_the_proposal():
    agents = _agents(repeat_proposal=True)
    _share(agents, NOW)
    _, prop = _propose(agents, 1, NOW)
    assert agents[1].tick(NOW + 0.02).proposals == ()  # not within half a cycle
    (out,) = agents[2].on_proposal(prop, NOW + 0.01).outcomes  # answered; the answer is lost
    n_high = len(agents[2].adoptions)
    acts = agents[1].tick(NOW + 0.07)  # the next cycle, apply_at still ahead
    assert len(acts.proposals) == 1 and acts.proposals[0] is prop
    assert agents[1].stats["proposal_repeated"] == 1
    repeat = agents[2].on_proposal(acts.proposals[0], NOW + 0.08)
    assert len(repeat.outcomes) == 1 and repeat.outcomes[0] is out
    assert len(agents[2].adoptions) == n_high  # not solved, not adopted twice
    assert [(e.code, e.level) for e in repeat.events] == [(EventCode.REPEAT_ANSWERED, Level.INFO)]
    (adoption,) = agents[1].on_outcome(repeat.outcomes[0], NOW + 0.09).adoptions
    assert not adoption.timed_out and adoption.outcome is out.outcome
    k = adoption.first_step
    x2 = agents[2].intended.at_steps(np.arange(k, k + 41))
    assert min_separation(adoption.mine, x2) >= DELTA
    assert agents[1].tick(prop.apply_at + 0.01) == type(acts)()  # nothing left to time out
    # Without repeat_proposal the low only waits, and times out at apply_at.
    plain = _agents()
    _share(plain, NOW)
    _propose(plain, 1, NOW)
    assert plain[1].tick(NOW + 0.07).proposals == ()
    assert EventCode.EXCHANGE_TIMEOUT in _codes(plain[1].tick(prop.apply_at + 0.01))


@pytest.mark.parametrize("follow", [False, True])
def test_a_proposal_after_apply_at_is_followed_by_the_high(follow):
    agents = _agents(follow_late_proposal=follow)
    _share(agents, NOW)
    req, prop = _propose(agents, 1, NOW)
    assert prop.needs_peer  # the low alone cannot make delta
    # A link slower than the lead: the low times out and flies its revision alone ...
    (alone,) = agents[1].tick(prop.apply_at + 0.01).adoptions
    assert alone.timed_out
    arrived = prop.apply_at + 0.13  # ... and the proposal reaches the high after that.
    acts = agents[2].on_proposal(prop, arrived)
    k = grid_index(arrived, DT) + 1  # the high's next step boundary
    ks = np.arange(k, req.first_step + 41)  # steps both fly the exchange's trajectories
    apart = min_separation(agents[1].intended.at_steps(ks), agents[2].intended.at_steps(ks))
    if not follow:
        assert [o.outcome for o in acts.outcomes] == [OutcomeCode.REJECTED]
        assert agents[2].adoptions == [] and apart < DELTA  # the pair is not separated
        return
    assert acts.outcomes == ()  # nobody waits for an answer any more
    (a,) = acts.adoptions
    assert a.role == "high" and a.first_step == k and a.outcome is not OutcomeCode.FAILED
    assert _codes(acts) == [EventCode.LATE_PROPOSAL_FOLLOWED]
    assert apart >= DELTA  # the low's lone revision and the high's answer to it
    plan = agents[2].intended.plan
    off = np.max(np.abs(agents[2].intended.at_steps(ks)[:, 0:3] - plan.at_steps(ks)[:, 0:3]))
    assert off <= plan.rho + 1e-6  # inside its tube


@pytest.mark.parametrize("wait", [0.0, 0.2])
def test_the_high_resolves_alone_a_conflict_its_low_leaves_unanswered(wait):
    agents = _agents(rho=(0.06, 0.2), high_acts_after_s=wait)
    # An asymmetric link: UAS 2 (the high) hears UAS 1, UAS 1 hears nothing.
    agents[2].on_lookahead(agents[1].lookahead(NOW), NOW)
    assert agents[1].conflict_request(NOW) is None  # the low knows of no peer
    assert agents[2].conflict_request(NOW) is None  # the high yields to nobody
    assert agents[2].unanswered_request(NOW) is None  # seen now: not yet due (or never)
    t = NOW + 0.2
    agents[2].on_lookahead(agents[1].lookahead(t), t)
    req = agents[2].unanswered_request(t)
    if wait == 0.0:
        assert req is None  # Algorithm 1: the high waits for the low, whatever comes
        return
    assert req is not None and req.alone and req.peer == 1
    d = make_policy("greedy", DoubleIntegrator(dt=DT)).decide(req.case)
    acts = agents[2].begin_exchange(req, d, "greedy", t)
    assert acts.proposals == () and acts.outcomes == ()  # nobody to tell: it is not heard
    (a,) = acts.adoptions
    assert a.role == "high" and a.outcome is OutcomeCode.REVISED
    assert EventCode.UNANSWERED_CONFLICT in _codes(acts)
    ks = np.arange(req.first_step, req.first_step + 41)
    x1, x2 = agents[1].intended.at_steps(ks), agents[2].intended.at_steps(ks)
    assert min_separation(x1, x2) >= DELTA - 1e-9
    # Not again on the same look-ahead of the peer, nor on a newer one: the conflict is gone.
    assert agents[2].unanswered_request(t + 0.05) is None
    t2 = t + 0.1
    agents[2].on_lookahead(agents[1].lookahead(t2), t2)
    assert agents[2].unanswered_request(t2 + 0.4) is None


def test_a_low_that_proposes_keeps_the_high_from_acting_alone():
    agents = _agents(high_acts_after_s=0.3)
    _share(agents, NOW)
    assert agents[2].unanswered_request(NOW) is None  # the conflict is seen from NOW
    _, prop = _propose(agents, 1, NOW + 0.25)
    rejected = dataclasses.replace(prop, to_lookahead_sequence=0)  # any proposal: it is on it
    agents[2].on_proposal(rejected, NOW + 0.26)
    assert agents[2].unanswered_request(NOW + 0.35) is None  # the wait starts again


def test_late_outcome_counts_as_timeout():
    agents = _agents()
    _share(agents, NOW)
    _, prop = _propose(agents, 1, NOW)
    out = agents[2].on_proposal(prop, NOW + 0.01).outcomes[0]
    acts = agents[1].on_outcome(out, prop.apply_at + 0.001)
    assert EventCode.LATE_OUTCOME in _codes(acts) and EventCode.EXCHANGE_TIMEOUT in _codes(acts)
    (adoption,) = acts.adoptions
    assert adoption.timed_out
    # The high adopted against this very revision: the pair flown is still separated.
    k = adoption.first_step
    x2 = agents[2].intended.at_steps(np.arange(k, k + 41))
    assert min_separation(adoption.mine, x2) >= DELTA


def test_service_missing_falls_back_to_local_greedy_in_the_same_cycle():
    agents = _agents()
    _share(agents, NOW)
    req = agents[1].conflict_request(NOW)
    acts = agents[1].begin_exchange(req, None, "", NOW, "service timed out after 0.05 s")
    assert EventCode.FALLBACK_POLICY in _codes(acts)
    (prop,) = acts.proposals
    expected = make_policy("greedy", DoubleIntegrator(dt=DT)).decide(req.case)
    assert prop.policy == "greedy"
    np.testing.assert_array_equal(prop.decisions, expected)
    assert agents[1].stats["fallback_policy"] == 1
    # Invalid decisions (wrong length) from a service are replaced in the same way.
    agents = _agents()
    _share(agents, NOW)
    req = agents[1].conflict_request(NOW)
    acts = agents[1].begin_exchange(req, np.zeros(7, dtype=int), "lstm", NOW)
    assert EventCode.FALLBACK_POLICY in _codes(acts) and acts.proposals[0].policy == "greedy"


def test_silent_peer_expires_after_its_validity():
    agents = _agents(validity_s=0.5)
    las = _share(agents, NOW)
    assert agents[1].tick(las[2].t0 + 0.45).events == ()
    acts = agents[1].tick(las[2].t0 + 0.55)
    assert [e.code for e in acts.events] == [EventCode.PEER_EXPIRED]
    assert acts.events[0].peer == 2
    assert agents[1].conflict_request(las[2].t0 + 0.55) is None


def test_campc_starts_from_the_measured_state():
    agents = _agents()
    _share(agents, NOW)
    sp = agents[1].setpoint(NOW - 0.02)
    err = np.array([0.01, -0.005, 0.002, 0.0, 0.0, 0.0])
    agents[1].on_odometry(NOW - 0.02, np.concatenate([sp.position, sp.velocity]) + err)
    req = agents[1].conflict_request(NOW)
    planned = agents[1].intended.at_steps(np.array([req.first_step]))[0]
    np.testing.assert_allclose(req.low.states[0], planned + err, atol=1e-12)
    # Tubes stay on the mission plan, whatever the start state.
    np.testing.assert_allclose(
        req.low.tube_centers,
        agents[1].intended.plan.at_steps(np.arange(req.first_step, req.first_step + 41))[:, :3],
    )
    with pytest.raises(ValueError, match="odometry"):
        agents[1].on_odometry(NOW, np.full(6, np.nan))


def test_an_infeasible_campc1_is_reported_without_searching_other_decisions():
    # 0.5 m off its 0.06 m tube, the low cannot get back in: its CA-MPC_1 is infeasible
    # whatever the decisions (every separation row has its slack), so the candidate
    # search has nothing to find; the outcome is the one without a search, at one LP.
    outcomes = {}
    for search in (0, 4):
        agents = _agents(candidate_search=search)
        _share(agents, NOW)
        sp = agents[1].setpoint(NOW - 0.02)
        off = np.array([0.0, 0.5, 0.0, 0.0, 0.0, 0.0])
        agents[1].on_odometry(NOW - 0.02, np.concatenate([sp.position, sp.velocity]) + off)
        req = agents[1].conflict_request(NOW)
        acts = agents[1].begin_exchange(req, None, "", NOW, "no service in this test")
        outcomes[search] = (_codes(acts), acts.proposals, agents[1].stats["lp_solves"])
    assert EventCode.CAMPC_FAILED in outcomes[4][0] and outcomes[4][1] == ()
    assert outcomes[4] == outcomes[0]
    assert outcomes[4][2] == 1


def test_after_an_infeasible_campc1_only_the_cycle_tries_again_in_that_step():
    # A low 0.5 m off its tube: its CA-MPC_1 is infeasible. A peer look-ahead arriving in
    # the same step starts no second exchange (the same verdict, one more LP); the cycle
    # of that step may, and so may a look-ahead of the next step.
    agents = _agents()
    low = agents[1]
    _share(agents, NOW)
    sp = low.setpoint(NOW - 0.02)
    off = np.array([0.0, 0.5, 0.0, 0.0, 0.0, 0.0])
    low.on_odometry(NOW - 0.02, np.concatenate([sp.position, sp.velocity]) + off)
    acts = low.begin_exchange(low.conflict_request(NOW), None, "", NOW, "no service")
    assert EventCode.CAMPC_FAILED in _codes(acts)
    later = NOW + 0.03  # same grid step
    low.on_lookahead(agents[2].lookahead(later), later)
    assert low.conflict_request(later, peer=2) is None
    assert low.conflict_request(later) is not None  # the cycle
    nxt = NOW + DT
    low.on_lookahead(agents[2].lookahead(nxt), nxt)
    assert low.conflict_request(nxt, peer=2) is not None


def test_the_search_emulates_an_infeasible_peer_once(monkeypatch):
    # The peer's look-ahead runs 0.5 m from its tube: its CA-MPC_2 is infeasible for any
    # revision of the low and any decisions, so the search emulates it once, not once
    # per candidate, and proposes what it would have proposed.
    def run(skip: bool):
        agents = _agents(candidate_search=4)
        _share(agents, NOW)
        la = agents[2].lookahead(NOW)
        shifted = la.tube_centers + np.array([0.0, 0.0, 0.5])
        agents[1].on_lookahead(dataclasses.replace(la, tube_centers=shifted), NOW)
        sides = []
        solve_once = ProtocolAgent._solve_once

        def spy(self, priority, *args, **kwargs):
            res = solve_once(self, priority, *args, **kwargs)
            sides.append(priority)
            return res

        with monkeypatch.context() as m:
            m.setattr(ProtocolAgent, "_solve_once", spy)
            if not skip:  # no status reads as infeasible: every CA-MPC_2 is solved
                m.setattr(
                    "l2f_deconflict.protocol.candidates.CampcStatus",
                    types.SimpleNamespace(INFEASIBLE=None),
                )
            req = agents[1].conflict_request(NOW)
            acts = agents[1].begin_exchange(req, None, "", NOW, "no service in this test")
        return acts.proposals, sides

    (prop,), sides = run(skip=True)
    (full,), sides_full = run(skip=False)
    assert sides.count(1) == 1 < sides_full.count(1)
    np.testing.assert_array_equal(prop.decisions, full.decisions)
    np.testing.assert_array_equal(prop.revised.states, full.revised.states)


def test_config_validation_names_the_field():
    with pytest.raises(ValueError, match="uas_id"):
        ProtocolConfig(uas_id=0, priority=1)
    with pytest.raises(ValueError, match="delta"):
        ProtocolConfig(uas_id=1, priority=1, delta=-0.1)
    with pytest.raises(ValueError, match="lead_steps"):
        ProtocolConfig(uas_id=1, priority=1, lead_steps=0)
    with pytest.raises(ValueError, match="separation_margin"):
        ProtocolConfig(uas_id=1, priority=1, separation_margin=-0.01)
    with pytest.raises(ValueError, match="tube_margin"):
        ProtocolConfig(uas_id=1, priority=1, tube_margin=float("nan"))
    with pytest.raises(ValueError, match="terminal_margin"):
        ProtocolConfig(uas_id=1, priority=1, terminal_margin=-0.05)
    with pytest.raises(ValueError, match="others_weight_high must be finite and > 0, got 0"):
        ProtocolConfig(uas_id=1, priority=1, others_weight_high=0)
    with pytest.raises(ValueError, match="others_rule must be one of .*, got 'all'"):
        ProtocolConfig(uas_id=1, priority=1, others_rule="all")
    cfg = ProtocolConfig(uas_id=1, priority=1, delta=0.1, separation_margin=0.04, tube_margin=0.3)
    assert cfg.resolve_delta == pytest.approx(0.14)
    assert cfg.tube_radius(0.2) == 0.0 and cfg.tube_radius(0.5) == pytest.approx(0.2)


def test_lookahead_cut_before_the_plan_starts_expires_after_reception():
    # A broadcast node cutting a plan that starts in 8 s sends t0 in the future: a peer
    # silent after that must still expire validity seconds after it was heard.
    agents = _agents(validity_s=0.5)
    early = dataclasses.replace(agents[2].lookahead(NOW), t0=NOW + 8.0, sequence=30)
    agents[1].on_lookahead(early, NOW)
    assert agents[1].tick(NOW + 0.45).events == ()
    assert [e.code for e in agents[1].tick(NOW + 0.55).events] == [EventCode.PEER_EXPIRED]


def test_relayed_lookahead_replaces_a_plan_broadcast_with_another_numbering():
    # The broadcast node's own plan look-aheads (monitor mode) and the CA-MPC node's
    # relayed ones number independently: the one received last is held.
    agents = _agents()
    monitor = dataclasses.replace(agents[2].lookahead(NOW), t0=NOW + 8.0, sequence=30)
    agents[1].on_lookahead(monitor, NOW)
    relayed = agents[2].lookahead(NOW + 0.1)
    assert relayed.sequence < monitor.sequence and relayed.t0 < monitor.t0
    agents[1].on_lookahead(relayed, NOW + 0.1)
    req = agents[1].conflict_request(NOW + 0.1)
    assert req is not None and req.high.sequence == relayed.sequence
    # A repeated copy does not refresh the expiry.
    agents[1].on_lookahead(relayed, NOW + 0.4)
    assert agents[1].stats["lookahead_duplicate"] == 1
    assert [e.code for e in agents[1].tick(relayed.t0 + 0.55).events] == [EventCode.PEER_EXPIRED]


@pytest.mark.parametrize("segments", [False, True])
def test_the_request_names_the_earliest_of_many_conflicts_as_a_dense_check_finds_them(segments):
    # Eight peers cross UAS 1's window on straight lines, several within resolve_delta at
    # different steps (some past the end of their look-ahead: extrapolated), one beyond
    # comm_range at the window's start, one that yields to UAS 1 (priority -1). The one
    # batched check of a cycle must agree with a dense sampling of each pair, and a
    # peer's own look-ahead must start an exchange exactly when that peer is in conflict.
    # Gaps at the samples, or between them too with segment_separation.
    agent = _agents(segment_separation=segments)[1]
    cfg = agent.config
    k_now = grid_index(NOW, DT)
    ks = np.arange(k_now + cfg.lead_steps, k_now + cfg.lead_steps + cfg.horizon + 1)
    mine = agent.intended.at_steps(ks)
    rng = np.random.default_rng(11)
    expected = {}
    for uid in range(2, 10):
        at = int(rng.integers(3, 41))  # window index where it passes closest
        offset = rng.uniform(-0.12, 0.12, 3)
        vel = rng.uniform(-0.6, 0.6, 3)
        if uid == 9:  # from more than 10 m away, in conflict at step 38
            at, offset, vel = 38, np.full(3, 0.05), np.array([3.0, 0.0, 0.0])
        # Its look-ahead starts at this step and has N + 1 samples: it ends lead_steps
        # before the window does.
        steps = np.arange(k_now, k_now + cfg.horizon + 1)
        pos = mine[at, 0:3] + offset + np.outer((steps - ks[at]) * DT, vel)
        states = np.hstack([pos, np.tile(vel, (len(steps), 1))])
        priority = -1 if uid == 8 else uid
        la = LookAheadData(uid, priority, 1, Source.PLAN, k_now * DT, DT, 0.1, 0.5, states, pos)
        agent.on_lookahead(la, NOW)
        theirs_pos = mine[at, 0:3] + offset + np.outer((ks - ks[at]) * DT, vel)
        theirs = np.hstack([theirs_pos, np.tile(vel, (len(ks), 1))])
        sub = 20 if segments else 1
        if segments:
            gaps = continuous_separation(mine, theirs, DT, sub)
        else:
            gaps = np.abs(mine[:, 0:3] - theirs_pos).max(axis=1)
        near = np.max(np.abs(mine[0, 0:3] - theirs_pos[0])) <= cfg.comm_range
        if near and priority > cfg.priority and gaps.min() < cfg.resolve_delta:
            expected[uid] = (int(np.argmax(gaps < cfg.resolve_delta)) // sub, gaps.min())
    assert len(expected) >= 3 and 8 not in expected and 9 not in expected
    first = min(expected, key=lambda u: (expected[u][0], u))
    req = agent.conflict_request(NOW)
    assert req.peer == first and req.first_conflict == expected[first][0]
    assert req.min_gap == pytest.approx(expected[first][1], abs=1e-9)
    for uid in range(2, 10):
        single = agent.conflict_request(NOW, peer=uid)
        assert (single is not None) == (uid in expected), uid
        if single is not None:
            assert single.peer == first  # still the earliest conflict of all
