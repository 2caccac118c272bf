"""Properties of the protocol at absurd times (hypothesis): a plan spanning too long is
refused, an adoption long after the plan holds no step-by-step past, and a proposal to adopt
beyond the horizon is rejected as bad input. Each was an unbounded allocation before."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from l2f_core.min_jerk import rest_to_rest
from l2f_deconflict.protocol import (
    EventCode,
    IntendedTrajectory,
    OutcomeCode,
    PlanGrid,
    ProtocolAgent,
    ProtocolConfig,
)
from l2f_deconflict.protocol.grid import MAX_PLAN_STEPS

DT = 0.1


def _plan_states(p0, pf) -> np.ndarray:
    p, v = rest_to_rest(np.asarray(p0, float), np.asarray(pf, float), 4.0, DT)
    return np.hstack([p, v])


@given(st.integers(2, 50), st.floats(0.0, 1e9), st.floats(1.0001, 1e300))
def test_a_plan_spanning_more_steps_than_held_is_refused(k, t0, factor):
    dt = factor * MAX_PLAN_STEPS * DT / (k - 1)  # (k - 1) dt: more than MAX_PLAN_STEPS steps
    states = np.zeros((k, 6))
    with pytest.raises(ValueError, match="plan spans .* more than 1000000 steps"):
        PlanGrid(t0, dt, states, 0.1, DT)


@given(st.integers(MAX_PLAN_STEPS, 2 * 10**10), st.floats(-1.0, 1.0))
def test_an_adoption_long_after_the_plan_holds_a_bounded_trajectory(k_late, dz):
    plan = PlanGrid(3.0, DT, _plan_states([0, 0, 1], [2, 0, 1]), 0.1, DT)
    intended = IntendedTrajectory(plan)
    k_a = plan.k_hi + k_late
    revision = plan.at_steps(np.full(41, plan.k_hi))
    revision[:, 2] += dz * np.sin(np.linspace(0.0, np.pi, 41))
    intended.adopt(k_a, revision)
    assert intended._states.shape[0] <= 41 + 20
    np.testing.assert_array_equal(intended.at_steps(np.arange(k_a, k_a + 41)), revision)
    hover = plan.at_steps(np.array([plan.k_hi + 1]))  # the plan's end, at rest
    np.testing.assert_array_equal(intended.at_steps(np.array([k_a - 1, k_a + 60])), [*hover] * 2)


def test_a_low_resolving_alone_long_after_its_plan_adopts_without_holding_the_past():
    now = 1.8e9  # the wall clock; the plan on another clock: t0 = 3 s
    config = ProtocolConfig(uas_id=1, priority=1)
    low = ProtocolAgent(config, epoch=1)
    low.set_plan(3.0, DT, _plan_states([0, 0, 1], [2, 0, 1]), 0.06)
    high = ProtocolAgent(ProtocolConfig(uas_id=2, priority=2), epoch=2)
    high.set_plan(now + 0.5, DT, _plan_states([4, 0.01, 1], [0, 0.01, 1]), 0.07)
    low.on_lookahead(high.lookahead(now), now)
    request = low.conflict_request(now)
    assert request is not None  # the high flies through the low's hover point
    proposal = low.begin_exchange(request, None, "", now, "").proposals[0]
    acts = low.tick(proposal.apply_at + 1e-3)  # unanswered: resolved alone at apply_at
    assert any(e.code == EventCode.EXCHANGE_TIMEOUT for e in acts.events)
    assert low.intended._states.shape[0] < 100


@functools.cache
def _proposal():
    p1, v1 = rest_to_rest([0.0, 0.0, 1.0], [2.0, 0.02, 1.0], 6.0, DT)
    p2, v2 = rest_to_rest([2.0, 0.0, 1.0], [0.0, -0.02, 1.0], 6.0, DT)
    low = ProtocolAgent(ProtocolConfig(uas_id=1, priority=1), epoch=1)
    low.set_plan(3.037, DT, np.hstack([p1, v1]), 0.06)
    high_plan = (3.371, DT, np.hstack([p2, v2]), 0.07)
    high = ProtocolAgent(ProtocolConfig(uas_id=2, priority=2), epoch=2)
    high.set_plan(*high_plan)
    now = 5.63
    low.on_lookahead(high.lookahead(now), now)
    req = low.conflict_request(now)
    return low.lookahead(now), low.begin_exchange(req, None, "", now, "").proposals[0], high_plan


@settings(max_examples=20)
@given(st.integers(41, 10**12))
def test_a_proposal_to_adopt_beyond_the_horizon_is_rejected_as_bad_input(steps_ahead):
    low_lookahead, prop, high_plan = _proposal()
    now = 5.64
    high = ProtocolAgent(ProtocolConfig(uas_id=2, priority=2), epoch=2)
    high.set_plan(*high_plan)
    high.on_lookahead(low_lookahead, now)
    ahead = steps_ahead * DT
    far = dataclasses.replace(
        prop,
        apply_at=prop.apply_at + ahead,
        revised=dataclasses.replace(prop.revised, t0=prop.revised.t0 + ahead),
    )
    acts = high.on_proposal(far, now)
    assert [o.outcome for o in acts.outcomes] == [OutcomeCode.REJECTED]
    assert any(e.code == EventCode.BAD_INPUT and "horizon" in e.detail for e in acts.events)
    assert high.intended._states.shape[0] < 200


def test_the_same_proposal_within_the_horizon_is_answered():
    low_lookahead, prop, high_plan = _proposal()
    high = ProtocolAgent(ProtocolConfig(uas_id=2, priority=2), epoch=2)
    high.set_plan(*high_plan)
    high.on_lookahead(low_lookahead, 5.64)
    assert high.on_proposal(prop, 5.64).outcomes[0].outcome != OutcomeCode.REJECTED
