"""Bad input at the nodes' subscriber callbacks (hypothesis; in this process, a private
context): each broken message is rejected, logged or reported, and the node goes on -- the
good message after it is still taken. The callbacks are called as the executor calls them;
the conversions' own properties are in l2f_deconflict/test/test_conversions_properties.py.
"""

from __future__ import annotations

import importlib.util
import itertools
import json
import math
import os
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from l2f_interfaces.msg import (
    Event,
    FullStateSetpoint,
    LookAhead,
    MissionPlan,
    ResolutionProposal,
)
from l2f_interfaces.srv import ResolveConflict
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.parameter import Parameter

from l2f_core.min_jerk import rest_to_rest
from l2f_core.ros.readiness import RECORDING_MATCHED
from l2f_deconflict.nodes.ca_mpc_node import CaMpcNode
from l2f_deconflict.nodes.conflict_resolution_server import ConflictResolutionServer
from l2f_deconflict.nodes.conversions import (
    array_to_points,
    array_to_vectors,
    make_lookahead,
    seconds_to_time,
)
from l2f_deconflict.nodes.trajectory_broadcast_node import TrajectoryBroadcastNode
from l2f_deconflict.protocol.grid import MAX_PLAN_STEPS
from l2f_sim.nodes.plan_follower_node import PlanFollowerNode
from l2f_sim.nodes.simulator_node import SimulatorNode
from l2f_sim.nodes.viz_node import VizNode

pytestmark = pytest.mark.nodes

_STRATEGIES = Path(__file__).parents[2] / "ros2_ws/src/l2f_deconflict/test/message_strategies.py"
_spec = importlib.util.spec_from_file_location("message_strategies", _STRATEGIES)
ms = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ms)

DT = 0.1
FEW = settings(max_examples=25)
"""Each example runs a node's callback: fewer than the profile's."""
_LATER = itertools.count()


@pytest.fixture(scope="module")
def context():
    """One private context for the module's nodes (hypothesis reruns the tests' bodies)."""
    import rclpy

    ctx = Context()
    rclpy.init(context=ctx, domain_id=101 + (os.getpid() * 7 + 53) % 100)
    try:
        yield ctx
    finally:
        ctx.try_shutdown()


def _plan(t0: float, uas_id: int = 1) -> MissionPlan:
    p, v = rest_to_rest([0.0, 0.0, 1.0], [2.0, 0.0, 1.0], 4.0, DT)
    msg = MissionPlan(uas_id=uas_id, dt=DT, rho=0.06, satisfied=True)
    msg.t0 = seconds_to_time(t0)
    msg.positions = array_to_points(p)
    msg.velocities = array_to_vectors(v)
    return msg


def _lookahead(uas_id: int, sequence: int, t0: float) -> LookAhead:
    """A peer 10 m away from every plan here: heard, never in conflict."""
    ts = DT * np.arange(41)
    states = np.column_stack([0 * ts, 10 + 0 * ts, 1 + 0 * ts, 0 * ts, 0 * ts, 0 * ts])
    return make_lookahead(
        uas_id=uas_id,
        priority=uas_id,
        sequence=sequence,
        source=0,
        t0=round(t0 / DT) * DT,
        dt=DT,
        rho=0.07,
        validity=0.5,
        states=states,
        tube_centers=None,
        frame_id="map",
        stamp=seconds_to_time(t0),
    )


def _bad_plans() -> st.SearchStrategy[MissionPlan]:
    """Plans with a non-finite value, too few or mismatched steps, a bad dt or t0."""

    def broken(kind_and_value):
        kind, value, k = kind_and_value
        msg = _plan(1.0)
        if kind in ("position", "velocity") and np.isfinite(value):
            value = math.nan
        if kind == "position":
            msg.positions[k % len(msg.positions)].y = value
        elif kind == "velocity":
            msg.velocities[k % len(msg.velocities)].z = value
        elif kind == "steps":
            msg.positions = msg.positions[: k % 2]
        elif kind == "counts":
            msg.velocities = msg.velocities[:-1]
        elif kind == "dt":
            msg.dt = value if not np.isfinite(value) else -abs(value)
        else:
            msg.t0.nanosec = 10**9 + k
        return msg

    kinds = st.sampled_from(["position", "velocity", "steps", "counts", "dt", "t0"])
    values = st.sampled_from([*ms.NON_FINITE, 0.0])
    return st.tuples(kinds, values, st.integers(0, 100)).map(broken)


# --- the CA-MPC node ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def ca_mpc(context):
    """UAS 1's CA-MPC node on the wall clock, holding a plan that starts at its clock's time."""
    overrides = [
        Parameter("uas_id", value=1),
        Parameter("resolve_service", value="/l2f/no_such_service"),
    ]
    node = CaMpcNode(context=context, namespace="/uas_1", parameter_overrides=overrides)
    node._on_plan(_plan(node._now()))
    assert node._agent.intended is not None
    try:
        yield node
    finally:
        node.destroy_node()


def _hand_on(node: CaMpcNode, msg: LookAhead) -> None:
    node._hub._hand_on(msg, time.monotonic())  # what the hub's subscription callback does


@FEW
@given(ms.corrupted_lookaheads("lookahead"), st.integers(0, 2**32 - 1))
def test_a_broken_peer_lookahead_is_reported_and_the_next_good_one_held(ca_mpc, case, seq):
    msg, field = case
    if not field.endswith("uas_id"):
        msg.uas_id = 2
    before = ca_mpc.counts.get("bad_input", 0)
    _hand_on(ca_mpc, msg)
    assert ca_mpc.counts["bad_input"] == before + 1
    _hand_on(ca_mpc, _lookahead(2, seq, ca_mpc._now()))
    assert ca_mpc._agent.peer_lookahead(2).sequence == seq


@settings(max_examples=4)
@given(st.integers(10**4, 10**5), st.booleans())
def test_a_huge_lookahead_or_proposal_is_handled_and_the_node_goes_on(ca_mpc, steps, huge_dt):
    ts = DT * np.arange(steps)
    states = np.column_stack([ts, 10 + 0 * ts, 1 + 0 * ts, 1 + 0 * ts, 0 * ts, 0 * ts])
    big = make_lookahead(
        uas_id=4,
        priority=0,  # yields to UAS 1: its proposals are answered
        sequence=1,
        source=1,
        t0=round(ca_mpc._now() / DT) * DT,
        dt=1e300 if huge_dt else DT,
        rho=0.1,
        validity=1e300,
        states=states,
        tube_centers=states[:, 0:3],
        frame_id="map",
        stamp=seconds_to_time(ca_mpc._now()),
    )
    _hand_on(ca_mpc, big)  # a valid look-ahead of absurd size and step: held
    proposal = ResolutionProposal(from_uas=4, to_uas=1, revised=big, decisions=[0] * steps)
    proposal.apply_at, proposal.exchange_id = big.t0, next(_LATER)  # not a repeat
    before = ca_mpc.counts.get("bad_input", 0)
    ca_mpc._on_proposal(proposal)  # not the horizon's length (or step): bad input
    assert ca_mpc.counts["bad_input"] == before + 1
    ca_mpc._on_cycle()
    assert ca_mpc._agent.lookahead(ca_mpc._now()) is not None


@FEW
@given(st.data())
def test_broken_proposals_and_outcomes_are_reported_and_the_node_cycles_on(ca_mpc, data):
    from l2f_interfaces.msg import ResolutionOutcome

    revised, _ = data.draw(ms.corrupted_lookaheads("revised"))
    proposal = ResolutionProposal(from_uas=2, to_uas=1, exchange_id=data.draw(ms.UINT32))
    proposal.revised = revised
    proposal.decisions = data.draw(st.lists(st.integers(0, 255), max_size=45))
    proposal.slack = data.draw(st.sampled_from([math.nan, 0.0, math.inf]))
    outcome = ResolutionOutcome(from_uas=2, to_uas=1, exchange_id=data.draw(ms.UINT32))
    outcome.outcome = data.draw(st.integers(0, 255))
    outcome.min_separation = math.nan if outcome.outcome <= 4 else 0.0
    before = ca_mpc.counts.get("bad_input", 0)
    ca_mpc._on_proposal(proposal)
    ca_mpc._on_outcome(outcome)
    assert ca_mpc.counts["bad_input"] == before + 2
    ca_mpc._on_cycle()  # still cycling: a look-ahead of its plan
    assert ca_mpc._agent.lookahead(ca_mpc._now()) is not None


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")  # NaN rotated
@pytest.mark.filterwarnings("ignore:overflow:RuntimeWarning")
@FEW
@given(
    st.sampled_from(["position", "orientation", "twist", "scale", "stamp"]),
    st.sampled_from("xyz"),
    st.sampled_from(ms.NON_FINITE),
    st.sampled_from([0.0, 0.5, 2.0, 1e300]),
    ms.BAD_TIMES,
)
def test_bad_odometry_is_counted_and_the_next_good_sample_taken(
    ca_mpc, part, axis, value, scale, when
):
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = "map", "uas_1/base_link"
    msg.pose.pose.orientation.w = 1.0
    msg.twist.twist.linear.x = 0.5
    if part == "stamp":
        msg.header.stamp = when
    elif part == "scale":  # the twist is rotated by the orientation: it must be a unit one
        msg.pose.pose.orientation.w = scale
    else:
        target = {
            "position": msg.pose.pose.position,
            "orientation": msg.pose.pose.orientation,
            "twist": msg.twist.twist.linear,
        }[part]
        setattr(target, axis, value)
    before = ca_mpc.counts.get("bad_odom", 0)
    ca_mpc._on_odom(msg)
    assert ca_mpc.counts["bad_odom"] == before + 1
    good = Odometry()
    good.header.stamp = seconds_to_time(ca_mpc._now())
    good.pose.pose.orientation.w = 1.0
    good.pose.pose.position.z = 1.0
    ca_mpc._on_odom(good)
    assert ca_mpc._agent._odom[1].tolist() == [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]


@FEW
@given(
    st.sampled_from(["service_timeout_s", "service_retry_s"]),
    st.sampled_from([*ms.NON_FINITE, -1.0, "0.1", True]),
    st.floats(0.001, 1.0),
)
def test_a_dynamic_parameter_set_out_of_range_is_refused_and_a_good_one_applied(
    ca_mpc, name, bad, good
):
    refused = ca_mpc.set_parameters([Parameter(name, value=bad)])[0]
    assert not refused.successful
    if isinstance(bad, float):  # a wrong type rclpy refuses itself, in its own words
        assert name in refused.reason and repr(bad) in refused.reason
    assert ca_mpc.set_parameters([Parameter(name, value=good)])[0].successful
    ca_mpc._on_cycle()  # applies it
    assert getattr(ca_mpc, f"_{name.removesuffix('_s')}") == good


@FEW
@given(_bad_plans() | st.floats(MAX_PLAN_STEPS * DT + 1.0, 1e9))
def test_a_bad_plan_is_reported_and_the_plan_held_kept(ca_mpc, msg):
    if isinstance(msg, float):  # valid, but starting that long after this node's clock
        msg = _plan(ca_mpc._now() + msg)
    held = ca_mpc._agent.intended
    before = ca_mpc.counts.get("bad_input", 0)
    ca_mpc._on_plan(msg)
    assert ca_mpc.counts["bad_input"] == before + 1
    assert ca_mpc._agent.intended is held


# --- the trajectory-broadcast node and the conflict-resolution server ---------------------


@pytest.fixture(scope="module")
def broadcast(context):
    overrides = [Parameter("uas_id", value=1)]
    node = TrajectoryBroadcastNode(
        context=context, namespace="/uas_b", parameter_overrides=overrides
    )
    try:
        yield node
    finally:
        node.destroy_node()


@FEW
@given(ms.corrupted_lookaheads("la"), st.integers(0, 2**32 - 1), _bad_plans())
def test_the_broadcast_node_drops_broken_lookaheads_and_plans_and_takes_good_ones(
    broadcast, case, seq, plan
):
    msg, field = case
    if not field.endswith("uas_id"):
        msg.uas_id = 3
    broadcast._on_lookahead(msg)
    assert all(uid != 0 for uid, _ in broadcast._peers.items())
    later = 50.0 + next(_LATER)  # the table keeps the newest: a later t0 replaces
    broadcast._on_lookahead(_lookahead(3, seq, later))
    assert dict(broadcast._peers.items())[3].sequence == seq
    if not field.endswith("uas_id"):
        msg.uas_id = 1  # as its own CA-MPC node's intended look-ahead: not forwarded
    broadcast._intended = None
    broadcast._on_intended(msg)
    assert broadcast._intended is None
    good = _lookahead(1, seq, 50.0)
    broadcast._on_intended(good)
    assert broadcast._intended[1] is good
    held = broadcast._plan
    broadcast._on_plan(plan)
    assert broadcast._plan is held
    broadcast._on_plan(_plan(1.0))
    assert broadcast._plan is not None and broadcast._plan[0] == 1.0


@pytest.fixture(scope="module")
def server(context):
    node = ConflictResolutionServer(context=context, namespace="/l2f_test")
    try:
        yield node
    finally:
        node.destroy_node()


@settings(max_examples=12)  # each example also asks a whole 41-step request
@given(ms.corrupted_lookaheads("high", steps=41), st.floats(1e-3, 1.0) | st.just(math.nan))
def test_the_server_answers_a_broken_request_with_its_reason_and_serves_on(server, case, delta):
    broken, field = case
    low = _lookahead(1, 1, 50.0)
    if not field.endswith(".t0"):
        broken.t0 = low.t0
    if not field.endswith(".dt"):
        broken.dt = low.dt
    if field != "high.rho":
        broken.rho = abs(broken.rho)  # a case needs tubes: rho < 0 is refused there too
    request = ResolveConflict.Request(low=low, high=broken, delta=delta)
    answer = server._on_request(request, ResolveConflict.Response())
    # What the server reads, in the order it checks: a broken id, validity or tube goes unread.
    if field.startswith(("high.positions", "high.velocities")):
        expected = field
    elif math.isnan(delta):
        expected = "delta"
    elif field in ("high.rho", "high.t0", "high.dt"):
        expected = field
    else:
        expected = None
    if expected is None:
        assert answer.success
    else:
        assert not answer.success and answer.message.startswith("invalid request:")
        assert expected in answer.message
    high = _lookahead(2, 1, 50.0)
    good = server._on_request(
        ResolveConflict.Request(low=low, high=high, delta=0.1), ResolveConflict.Response()
    )
    assert good.success and len(good.decisions) == 41


# --- the simulator, the plan follower and the visualisation -------------------------------


@pytest.fixture(scope="module")
def simulator(context):
    node = SimulatorNode(
        context=context,
        parameter_overrides=[
            Parameter("vehicle_ids", value=[1]),
            Parameter("initial_positions", value=[0.0, 0.0, 1.0]),
            Parameter("lockstep", value=False),
            Parameter("events_topic", value="/l2f/events_bad_input"),
        ],
    )
    try:
        yield node
    finally:
        node.destroy_node()


@FEW
@given(
    st.integers(0, 9),
    st.sampled_from(ms.NON_FINITE),
    ms.corrupted_lookaheads("intended"),
    st.floats(-5.0, 5.0),
)
def test_the_simulator_holds_its_setpoint_over_a_broken_one(simulator, k, value, case, x):
    good = FullStateSetpoint()
    good.position.x, good.position.z = x, 1.0
    simulator._on_setpoint(0, good)
    bad = FullStateSetpoint()
    fields = [bad.position, bad.velocity, bad.acceleration]
    if k == 9:
        bad.yaw = value
    else:
        setattr(fields[k // 3], "xyz"[k % 3], value)
    rejected = int(simulator.rejected[0])
    simulator._on_setpoint(0, bad)
    assert simulator.rejected[0] == rejected + 1
    np.testing.assert_allclose(simulator.world.setpoints[0][0], [x, 0.0, 1.0])
    msg, _ = case
    held = simulator._intended[0]
    msg.uas_id = min(msg.uas_id, 1)  # its own id, or the broken 0
    simulator._on_intended(0, msg)
    assert simulator._intended[0] is held
    simulator._on_intended(0, _lookahead(1, 1, 0.0))
    assert simulator._intended[0] is not None and simulator._intended[0] is not held


_JSON = st.recursive(
    st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=3), inner),
    max_leaves=6,
)


@FEW
@given(_JSON.map(json.dumps) | st.text(max_size=20) | st.just('{"/l2f/events": 1e400}'))
def test_the_simulator_ignores_a_broken_recorder_report_and_takes_the_next(simulator, detail):
    simulator._on_recorder_matches(Event(code=RECORDING_MATCHED, detail=detail))
    simulator._on_recorder_matches(Event(code=RECORDING_MATCHED, detail='{"/clock": 2}'))
    assert simulator._recorder_matches == {"/clock": 2}


@pytest.fixture(scope="module")
def plan_readers(context):
    """(plan follower of UAS 1, viz node of UAS 1)."""
    follower = PlanFollowerNode(
        context=context, parameter_overrides=[Parameter("uas_id", value=1)]
    )
    viz = VizNode(context=context, parameter_overrides=[Parameter("uas_ids", value=[1])])
    try:
        yield follower, viz
    finally:
        for node in (follower, viz):
            node.destroy_node()


@FEW
@given(_bad_plans())
def test_the_plan_follower_and_the_viz_node_refuse_a_broken_plan(plan_readers, plan):
    follower, viz = plan_readers
    follower._plan = None
    viz._plans.clear()
    follower._on_plan(plan)
    viz._on_plan(1, plan)
    assert follower._plan is None and 1 not in viz._plans
    good = _plan(1.0)
    follower._on_plan(good)
    viz._on_plan(1, good)
    assert follower._plan is not None and viz._plans[1] is good
