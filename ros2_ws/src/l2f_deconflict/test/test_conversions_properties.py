"""Properties of the message conversions (hypothesis): valid messages round-trip exactly,
and a message with one broken field raises ValueError naming that field -- no other
exception type, and no non-finite value or absurd stamp taken in."""

from __future__ import annotations

import importlib.util
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

pytest.importorskip("rclpy")
pytest.importorskip("l2f_interfaces")

from l2f_interfaces.msg import (  # noqa: E402
    LookAhead,
    MissionPlan,
)

from l2f_deconflict.nodes.conversions import (  # noqa: E402
    array_to_points,
    array_to_vectors,
    case_from_lookaheads,
    data_to_lookahead,
    lookahead_to_data,
    msg_to_outcome,
    msg_to_proposal,
    outcome_to_msg,
    plan_arrays,
    proposal_to_msg,
    seconds_to_time,
    time_to_seconds,
)
from l2f_deconflict.protocol import Outcome, OutcomeCode, Proposal  # noqa: E402

_spec = importlib.util.spec_from_file_location(
    "message_strategies", Path(__file__).with_name("message_strategies.py")
)
ms = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ms)


def _raises_naming(field: str, convert, *args) -> None:
    with pytest.raises(ValueError, match=re.escape(field)):
        convert(*args)


def _same_data(a, b) -> None:
    for f in ("uas_id", "priority", "sequence", "source", "t0", "dt", "rho", "validity"):
        assert getattr(a, f) == getattr(b, f), f
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.tube_centers, b.tube_centers)


# --- stamps -------------------------------------------------------------------------------


@given(ms.times(max_sec=2**20))
def test_a_time_of_a_simulated_flight_round_trips_to_the_nanosecond(stamp):
    back = seconds_to_time(time_to_seconds(stamp))
    assert (back.sec, back.nanosec) == (stamp.sec, stamp.nanosec)


@given(ms.times())
def test_any_valid_time_round_trips_within_float_resolution(stamp):
    back = seconds_to_time(time_to_seconds(stamp))
    error_ns = (back.sec - stamp.sec) * 10**9 + back.nanosec - stamp.nanosec
    assert abs(error_ns) <= 500  # float64 seconds near 2**31 s: 477 ns apart
    assert 0 <= back.nanosec < 10**9


@given(ms.BAD_TIMES, st.sampled_from(["lookahead.t0", "proposal.apply_at"]))
def test_a_time_before_zero_or_with_a_second_of_nanoseconds_is_refused(stamp, field):
    _raises_naming(field, time_to_seconds, stamp, field)


# --- look-aheads --------------------------------------------------------------------------


@given(ms.lookaheads(max_sec=2**20))
def test_a_valid_lookahead_round_trips_exactly(msg):
    data = lookahead_to_data(msg, "la")
    assert data.states.shape == (len(msg.positions) // 3, 6)
    back = data_to_lookahead(data, msg.header.frame_id, msg.header.stamp)
    assert (back.t0.sec, back.t0.nanosec) == (msg.t0.sec, msg.t0.nanosec)
    assert list(back.positions) == list(msg.positions)
    assert list(back.velocities) == list(msg.velocities)
    # Only the centres that differ from the positions travel: the same centres decode.
    _same_data(lookahead_to_data(back, "la"), data)


@given(ms.lookaheads())
def test_an_unknown_source_counts_as_a_revision(msg):
    msg.source = 2 + msg.sequence % 254
    assert lookahead_to_data(msg).source == LookAhead.SOURCE_REVISED


@given(ms.corrupted_lookaheads("la"))
def test_a_lookahead_with_a_broken_field_is_refused_naming_it(case):
    msg, field = case
    _raises_naming(field, lookahead_to_data, msg, "la")


# --- proposals and outcomes ---------------------------------------------------------------


@st.composite
def _proposals(draw) -> Proposal:
    revised = lookahead_to_data(draw(ms.lookaheads(max_sec=2**20)), "revised")
    n1 = revised.states.shape[0]
    return Proposal(
        from_uas=draw(st.integers(1, 2**32 - 1)),
        to_uas=draw(st.integers(1, 2**32 - 1)),
        exchange_id=draw(st.integers(0, 2**64 - 1)),
        from_lookahead_sequence=draw(ms.UINT32),
        to_lookahead_sequence=draw(ms.UINT32),
        apply_at=time_to_seconds(draw(ms.times(max_sec=2**20))),
        decisions=np.asarray(draw(st.lists(st.integers(0, 5), min_size=n1, max_size=n1))),
        policy=draw(st.sampled_from(["lstm", "greedy", "random", "milp", ""])),
        slack=draw(st.floats(0.0, 1e3) | st.just(math.inf)),
        needs_peer=draw(st.booleans()),
        revised=revised,
        adopted=draw(st.booleans()),
    )


@given(_proposals())
def test_a_valid_proposal_round_trips_exactly(p):
    back = msg_to_proposal(proposal_to_msg(p, "map", seconds_to_time(1.0)))
    for f in ("from_uas", "to_uas", "exchange_id", "from_lookahead_sequence"):
        assert getattr(back, f) == getattr(p, f), f
    assert back.to_lookahead_sequence == p.to_lookahead_sequence
    assert (back.apply_at, back.policy, back.slack) == (p.apply_at, p.policy, p.slack)
    assert (back.needs_peer, back.adopted) == (p.needs_peer, p.adopted)
    np.testing.assert_array_equal(back.decisions, p.decisions)
    _same_data(back.revised, p.revised)


@st.composite
def _broken_proposals(draw):
    msg = proposal_to_msg(draw(_proposals()), "map", seconds_to_time(1.0))
    kind = draw(st.sampled_from(["slack", "face", "apply_at", "revised"]))
    if kind == "slack":
        msg.slack = math.nan
        return msg, "proposal.slack"
    if kind == "face":
        k = draw(st.integers(0, len(msg.decisions) - 1))
        faces = list(msg.decisions)
        faces[k] = draw(st.integers(6, 255))
        msg.decisions = faces
        return msg, f"proposal.decisions[{k}] must be a SeparationFace 0..5"
    if kind == "apply_at":
        msg.apply_at = draw(ms.BAD_TIMES)
        return msg, "proposal.apply_at"
    msg.revised, field = draw(ms.corrupted_lookaheads("proposal.revised"))
    return msg, field


@given(_broken_proposals())
def test_a_proposal_with_a_broken_field_is_refused_naming_it(case):
    msg, field = case
    _raises_naming(field, msg_to_proposal, msg)


@st.composite
def _outcomes(draw) -> Outcome:
    revised = draw(st.none() | ms.lookaheads(max_sec=2**20))
    return Outcome(
        from_uas=draw(st.integers(1, 2**32 - 1)),
        to_uas=draw(st.integers(1, 2**32 - 1)),
        exchange_id=draw(st.integers(0, 2**64 - 1)),
        apply_at=time_to_seconds(draw(ms.times(max_sec=2**20))),
        outcome=draw(st.sampled_from(list(OutcomeCode))),
        slack=draw(st.floats(0.0, 1e3) | st.just(math.inf)),
        min_separation=draw(st.floats(0.0, 1e3) | st.just(math.inf)),
        revised=None if revised is None else lookahead_to_data(revised, "revised"),
    )


@given(_outcomes())
def test_a_valid_outcome_round_trips_exactly(o):
    back = msg_to_outcome(outcome_to_msg(o, "map", seconds_to_time(1.0)))
    for f in ("from_uas", "to_uas", "exchange_id", "apply_at", "slack", "min_separation"):
        assert getattr(back, f) == getattr(o, f), f
    assert back.outcome is o.outcome
    if o.revised is None:
        assert back.revised is None
    else:
        _same_data(back.revised, o.revised)


@st.composite
def _broken_outcomes(draw):
    msg = outcome_to_msg(draw(_outcomes()), "map", seconds_to_time(1.0))
    kind = draw(st.sampled_from(["outcome", "slack", "min_separation", "apply_at", "revised"]))
    if kind == "outcome":
        msg.outcome = draw(st.integers(5, 255))
        return msg, "outcome.outcome must be 0..4"
    if kind in ("slack", "min_separation"):
        setattr(msg, kind, math.nan)
        return msg, f"outcome.{kind}"
    if kind == "apply_at":
        msg.apply_at = draw(ms.BAD_TIMES)
        return msg, "outcome.apply_at"
    revised, field = draw(ms.corrupted_lookaheads("outcome.revised"))
    if len(revised.positions) == 0:  # no positions: an outcome without a trajectory
        revised.positions = ms.array_to_flat(np.full((1, 3), math.nan))
        field = "outcome.revised.positions[0]"
    msg.revised = revised
    return msg, field


@given(_broken_outcomes())
def test_an_outcome_with_a_broken_field_is_refused_naming_it(case):
    msg, field = case
    _raises_naming(field, msg_to_outcome, msg)


@given(
    ms.lookaheads(),
    st.sampled_from(["positions", "velocities"]),
    st.integers(0, 35),
    st.floats(min_value=3.5e38) | st.floats(max_value=-3.5e38),
)
def test_a_value_past_float32_arrives_as_inf_and_is_refused(msg, field, index, huge):
    values = list(getattr(msg, field))
    values[index % len(values)] = huge  # 1e300 stored in a float32[] field is inf
    setattr(msg, field, values)
    _raises_naming(
        f"la.{field}[{index % len(values) // 3}] is not finite", lookahead_to_data, msg, "la"
    )


# --- mission plans and conflict-resolution requests ---------------------------------------


@st.composite
def _plans(draw) -> MissionPlan:
    k = draw(st.integers(2, 30))
    finite = st.floats(-1e300, 1e300)
    p = np.asarray(draw(st.lists(finite, min_size=3 * k, max_size=3 * k))).reshape(k, 3)
    v = np.asarray(draw(st.lists(finite, min_size=3 * k, max_size=3 * k))).reshape(k, 3)
    msg = MissionPlan(uas_id=draw(st.integers(1, 2**32 - 1)), dt=draw(st.floats(1e-3, 10.0)))
    msg.rho = draw(st.floats(-10.0, 10.0))
    msg.t0 = draw(ms.times())
    msg.positions = array_to_points(p)
    msg.velocities = array_to_vectors(v)
    return msg


@given(_plans())
def test_a_valid_plan_converts_exactly(msg):
    t0, dt, states = plan_arrays(msg)
    assert t0 == time_to_seconds(msg.t0) and dt == msg.dt
    np.testing.assert_array_equal(states[:, 0], [q.x for q in msg.positions])
    np.testing.assert_array_equal(states[:, 5], [q.z for q in msg.velocities])


@st.composite
def _broken_plans(draw):
    msg = draw(_plans())
    kind = draw(st.sampled_from(["non_finite", "counts", "dt", "t0"]))
    if kind == "non_finite":
        field = draw(st.sampled_from(["positions", "velocities"]))
        points = getattr(msg, field)
        k = draw(st.integers(0, len(points) - 1))
        setattr(points[k], draw(st.sampled_from("xyz")), draw(st.sampled_from(ms.NON_FINITE)))
        return msg, f"plan.{field}[{k}] is not finite"
    if kind == "counts":
        msg.velocities = msg.velocities[: draw(st.integers(0, len(msg.velocities) - 1))]
        return msg, "velocities"
    if kind == "dt":
        msg.dt = draw(st.sampled_from([*ms.NON_FINITE, 0.0, -0.1]))
        return msg, "plan.dt"
    msg.t0 = draw(ms.BAD_TIMES)
    return msg, "plan.t0"


@given(_broken_plans())
def test_a_plan_with_a_broken_field_is_refused_naming_it(case):
    msg, field = case
    _raises_naming(field, plan_arrays, msg)


@st.composite
def _broken_requests(draw):
    low = draw(ms.lookaheads(steps=3))
    high = draw(ms.lookaheads(steps=3))
    high.t0, high.dt = low.t0, low.dt
    delta = draw(st.floats(1e-3, 1.0))
    kind = draw(st.sampled_from(["delta", "dt", "rho", "steps", "t0", "lookahead"]))
    if kind == "delta":
        return low, high, draw(st.sampled_from([*ms.NON_FINITE, 0.0, -0.1])), "delta"
    if kind == "dt":
        low.dt = high.dt = draw(st.sampled_from([*ms.NON_FINITE, 0.0, -0.1]))
        return low, high, delta, "low.dt"
    if kind == "rho":
        side = draw(st.sampled_from(["low", "high"]))
        (low if side == "low" else high).rho = draw(st.sampled_from(ms.NON_FINITE))
        return low, high, delta, f"{side}.rho"
    if kind == "steps":
        high.positions = high.velocities = ms.array_to_flat(np.zeros((4, 3)))
        return low, high, delta, "low has 3 steps but high has 4"
    if kind == "t0":
        low.t0 = high.t0 = draw(ms.BAD_TIMES)
        return low, high, delta, "low.t0"
    broken, field = draw(ms.corrupted_lookaheads("high", steps=3))
    if field.endswith(("uas_id", ".dt", ".validity", "tube_centers has", ".t0", ".rho")):
        broken.positions = ms.array_to_flat(np.full((3, 3), math.inf))  # not read: ids etc.
        field = "high.positions[0]"
    elif "tube_centers" in field:
        broken.velocities = broken.velocities[:-1]
        field = "high.velocities must hold 3 values per step"
    broken.t0, broken.dt = low.t0, low.dt
    return low, broken, delta, field


@given(_broken_requests())
def test_a_resolution_request_with_a_broken_field_is_refused_naming_it(case):
    low, high, delta, field = case
    _raises_naming(field, case_from_lookaheads, low, high, delta)


@given(ms.lookaheads(steps=3), st.floats(1e-3, 1.0))
def test_a_valid_resolution_request_gives_the_case_of_its_lookaheads(low, delta):
    low.rho = abs(low.rho)  # a case needs tubes (a look-ahead's rho < 0 is refused there)
    high = LookAhead(positions=low.velocities, velocities=low.positions, t0=low.t0, dt=low.dt)
    high.rho = 0.1
    case = case_from_lookaheads(low, high, delta)
    assert (case.delta, case.dt, case.rho1, case.rho2) == (delta, low.dt, low.rho, 0.1)
    np.testing.assert_array_equal(case.x1[:, 0:3].ravel(), np.asarray(low.positions))
    np.testing.assert_array_equal(case.x2[:, 3:6].ravel(), np.asarray(low.positions))
