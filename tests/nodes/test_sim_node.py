"""The simulator node over real DDS (in this process, a private context): setpoints in,
odometry / clock / events out; a NaN setpoint is logged, counted, reported and ignored.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from l2f_interfaces.msg import Event, FullStateSetpoint, LookAhead
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from l2f_core.ros.qos import PROTOCOL_QOS, STATE_QOS
from l2f_deconflict.nodes.conversions import make_lookahead
from l2f_sim.nodes.simulator_node import CLOCK_QOS, SimulatorNode

pytestmark = pytest.mark.nodes


def _setpoint(p, yaw=0.0, a=(0.0, 0.0, 0.0)) -> FullStateSetpoint:
    msg = FullStateSetpoint()
    msg.header.frame_id = "map"
    msg.position.x, msg.position.y, msg.position.z = (float(c) for c in p)
    msg.acceleration.x, msg.acceleration.y, msg.acceleration.z = (float(c) for c in a)
    msg.yaw = float(yaw)
    return msg


def test_nan_setpoint_is_ignored_logged_and_the_previous_one_held(
    rclpy_context, capfd, spin_until
):
    def _spin_until(executor, predicate, timeout_s=10.0):
        return spin_until(executor, predicate, timeout_s, period_s=0.02)

    yaw = math.pi / 2  # body x points north: the twist (child frame) differs from world
    sim = SimulatorNode(
        context=rclpy_context,
        parameter_overrides=[
            Parameter("vehicle_ids", value=[1]),
            Parameter("initial_positions", value=[0.0, 0.0, 1.0]),
            Parameter("initial_yaws", value=[yaw]),
            Parameter("lockstep", value=False),
            Parameter("real_time_factor", value=0.0),
        ],
    )
    peer = Node("peer", context=rclpy_context)
    pub = peer.create_publisher(FullStateSetpoint, "/uas_1/setpoint", STATE_QOS)
    odoms, events, clocks = [], [], []
    deep = QoSProfile(depth=200, reliability=ReliabilityPolicy.BEST_EFFORT)
    peer.create_subscription(Odometry, "/uas_1/odom", odoms.append, deep)
    peer.create_subscription(Event, "/l2f/events", events.append, PROTOCOL_QOS)
    peer.create_subscription(Clock, "/clock", clocks.append, CLOCK_QOS)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(sim)
    executor.add_node(peer)

    def received(count: int) -> bool:
        sim.take_setpoints()  # polled, not spun: the run loop takes them at each step
        return sim.received[0] == count

    try:
        assert _spin_until(
            executor,
            lambda: pub.get_subscription_count() > 0 and sim.count_subscribers("/l2f/events") > 0,
        )
        target = (0.4, 0.0, 1.2)
        pub.publish(_setpoint(target, yaw))
        assert _spin_until(executor, lambda: received(1))
        for _ in range(20):  # 0.5 s: flying east, mid-manoeuvre
            sim.step()
        _spin_until(executor, lambda: len(odoms) >= 10, 5.0)
        moving = odoms[-1]
        assert moving.header.frame_id == "map"
        assert moving.child_frame_id == "uas_1/base_link"
        # REP-105: twist in the child frame. Flying east with the nose north, the body-frame
        # velocity points to the vehicle's right (-y body).
        assert moving.twist.twist.linear.y < -0.2
        assert abs(moving.twist.twist.linear.x) < 0.3 * abs(moving.twist.twist.linear.y)
        for _ in range(60):
            sim.step()

        pub.publish(_setpoint((math.nan, 0.0, 1.2), yaw))  # depth 1: one at a time
        assert _spin_until(executor, lambda: received(2))
        pub.publish(_setpoint(target, yaw, a=(0.0, math.inf, 0.0)))
        assert _spin_until(executor, lambda: received(3))
        assert sim.rejected.tolist() == [2]
        for _ in range(80):  # 2 s more on the held setpoint
            sim.step()
        held = sim.world.setpoints[0][0]
        np.testing.assert_allclose(held, target)
        np.testing.assert_allclose(sim.world.positions[0], target, atol=0.02)
        assert _spin_until(executor, lambda: sum(e.code == "bad_input" for e in events) == 2)
        bad = [e for e in events if e.code == "bad_input"]
        assert all(e.uas_id == 1 and e.level == Event.LEVEL_WARN for e in bad)
        assert sim.time_s == pytest.approx(4.0)
        assert _spin_until(executor, lambda: clocks and clocks[-1].clock.sec == 4)
    finally:
        sim.destroy_node()
        peer.destroy_node()
    logged = capfd.readouterr()
    assert "uas 1: non-finite setpoint ignored (#1)" in logged.err + logged.out


def test_clock_ticks_at_its_own_rate_and_odometry_at_its_own(rclpy_context, spin_until):
    """/clock at ``clock_rate_hz`` (10), odometry at ``odom_rate_hz`` (40): every node on
    sim time wakes for each /clock message, and its 10 Hz timers need no more."""
    sim = SimulatorNode(
        context=rclpy_context,
        parameter_overrides=[
            Parameter("vehicle_ids", value=[1]),
            Parameter("initial_positions", value=[0.0, 0.0, 1.0]),
            Parameter("lockstep", value=False),
            Parameter("odom_rate_hz", value=40),
            Parameter("clock_rate_hz", value=10),
        ],
    )
    peer = Node("peer", context=rclpy_context)
    odoms, clocks = [], []
    deep = QoSProfile(depth=200, reliability=ReliabilityPolicy.BEST_EFFORT)
    peer.create_subscription(Odometry, "/uas_1/odom", odoms.append, deep)
    peer.create_subscription(Clock, "/clock", clocks.append, deep)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(sim)
    executor.add_node(peer)
    try:
        assert spin_until(
            executor,
            lambda: (
                sim.count_subscribers("/clock") > 0 and sim.count_subscribers("/uas_1/odom") > 0
            ),
        )
        for _ in range(40):  # 1 s of simulated time
            sim.step()
            executor.spin_once(timeout_sec=0.01)
        assert spin_until(executor, lambda: len(odoms) >= 40, 5.0)
        clock_ns = [c.clock.sec * 10**9 + c.clock.nanosec for c in clocks]
        assert clock_ns == [k * 100_000_000 for k in range(1, 11)]
        odom_ns = [o.header.stamp.sec * 10**9 + o.header.stamp.nanosec for o in odoms]
        assert odom_ns == [k * 25_000_000 for k in range(1, 41)]
    finally:
        sim.destroy_node()
        peer.destroy_node()
    bad = [Parameter("vehicle_ids", value=[1]), Parameter("initial_positions", value=[0.0] * 3)]
    with pytest.raises(ValueError, match="clock_rate_hz 15 must be > 0 and divide odom_rate"):
        SimulatorNode(
            context=rclpy_context, parameter_overrides=[*bad, Parameter("clock_rate_hz", value=15)]
        )


_HELD_AT_ZERO = [
    Parameter("vehicle_ids", value=[1]),
    Parameter("initial_positions", value=[0.0, 0.0, 1.0]),
    Parameter("initial_yaws", value=[0.0]),
    Parameter("lockstep", value=False),
    Parameter("real_time_factor", value=0.0),
    Parameter("duration_s", value=0.2),
]
"""One vehicle, a 0.2 s flight as fast as possible: the start-condition tests."""


def _clock_held_until(context, wait: Parameter, setup, release) -> None:
    """With ``wait`` the simulator hears vehicle 1's setpoints but keeps t = 0 (also after
    ``setup(peer)``) until ``release(peer)`` (which may return a node to destroy after);
    then it flies to the end."""
    import threading
    import time

    sim = SimulatorNode(context=context, parameter_overrides=[*_HELD_AT_ZERO, wait])
    peer = Node("peer", context=context)
    pub = peer.create_publisher(FullStateSetpoint, "/uas_1/setpoint", STATE_QOS)
    setup(peer)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(sim)
    runner = threading.Thread(target=sim.run, args=(executor,), daemon=True)
    runner.start()
    released = None
    try:
        deadline = time.monotonic() + 10.0
        while sim.received[0] == 0 and time.monotonic() < deadline:
            pub.publish(_setpoint((0.0, 0.0, 1.0)))
            time.sleep(0.1)
        assert sim.received[0] > 0, "the simulator heard no setpoint"
        time.sleep(1.0)  # streams ready, the condition not met: still waiting
        assert not sim.started
        released = release(peer)
        runner.join(timeout=10.0)
        assert sim.started and sim.finished
    finally:
        executor.shutdown(timeout_sec=1.0)
        for n in (sim, peer, released):
            if n is not None:
                n.destroy_node()


def test_the_clock_waits_for_the_named_service(rclpy_context):
    """With ``wait_for_service`` the simulated clock stays at 0 until a server of that
    service exists (a client alone does not count): the first conflicts of a flight must
    not fall back because the conflict-resolution service is still loading its model."""
    from l2f_interfaces.srv import ResolveConflict

    def serve(_peer):
        server = Node("server", context=rclpy_context)
        server.create_service(ResolveConflict, "/l2f/wait_test", lambda req, res: res)
        return server

    _clock_held_until(
        rclpy_context,
        Parameter("wait_for_service", value="/l2f/wait_test"),
        lambda peer: peer.create_client(ResolveConflict, "/l2f/wait_test"),
        serve,
    )


def test_the_clock_waits_for_the_plan_subscribers(rclpy_context):
    """With ``wait_plan_subscribers`` the simulated clock stays at 0 until every vehicle's
    plan topic has that many subscribers: a UAS node still discovering its planner would
    otherwise start its flight without the plan (a broadcast node of the head-on that heard
    its plan at 1.9 s of simulated time detected no conflict). A negative count is refused."""
    from l2f_interfaces.msg import MissionPlan

    from l2f_core.ros.qos import LATCHED_QOS

    with pytest.raises(ValueError, match="wait_plan_subscribers must be >= 0, got -1"):
        SimulatorNode(
            context=rclpy_context,
            parameter_overrides=[*_HELD_AT_ZERO, Parameter("wait_plan_subscribers", value=-1)],
        )

    def subscribe(peer):
        peer.create_subscription(MissionPlan, "/uas_1/plan", lambda _m: None, LATCHED_QOS)

    _clock_held_until(
        rclpy_context, Parameter("wait_plan_subscribers", value=1), lambda _peer: None, subscribe
    )


def test_the_clock_waits_until_the_nodes_hold_their_plans(rclpy_context):
    """With ``wait_plans_held`` the simulated clock stays at 0 until that many nodes of
    every vehicle have reported on the latched ready topic that they hold the plan: a
    subscriber on the graph is not enough (in a case-study run the planner's writer matched
    a CA-MPC node's reader 1.8 s into the flight, and that UAS flew into a conflict
    unresolved). The report of a node that started before the simulator still counts; a
    second report of the same node does not count twice, nor one of another vehicle."""
    from l2f_core.ros.readiness import PlanHeldReporter

    with pytest.raises(ValueError, match="wait_plans_held must be >= 0, got -2"):
        SimulatorNode(
            context=rclpy_context,
            parameter_overrides=[*_HELD_AT_ZERO, Parameter("wait_plans_held", value=-2)],
        )
    early = Node("early", context=rclpy_context)  # reports before the simulator exists
    PlanHeldReporter(early, 1).report()

    def setup(peer):
        for _ in range(2):  # the same node twice
            PlanHeldReporter(peer, 1).report()
        PlanHeldReporter(peer, 7).report()  # not a vehicle of this run

    def release(_peer):
        late = Node("late", context=rclpy_context)
        PlanHeldReporter(late, 1).report()
        return late

    try:
        _clock_held_until(rclpy_context, Parameter("wait_plans_held", value=3), setup, release)
    finally:
        early.destroy_node()


@pytest.mark.parametrize("mode", ["hold", "follow", "track"])
def test_a_vehicle_flies_on_its_intended_look_ahead(rclpy_context, spin_until, mode):
    # One setpoint at rest, then none: a stalled host. With follow_intended the vehicle
    # flies the look-ahead its CA-MPC node sent (0.5 m/s east from t = 0); without, the
    # setpoint's hold keeps it where it was. With track_intended it flies the look-ahead
    # although setpoints at rest keep coming.
    sim = SimulatorNode(
        context=rclpy_context,
        parameter_overrides=[
            Parameter("vehicle_ids", value=[1]),
            Parameter("initial_positions", value=[0.0, 0.0, 1.0]),
            Parameter("lockstep", value=False),
            Parameter("real_time_factor", value=0.0),
            Parameter("setpoint_hold", value="extrapolate"),
            Parameter("follow_intended", value=mode == "follow"),
            Parameter("track_intended", value=mode == "track"),
        ],
    )
    peer = Node("peer", context=rclpy_context)
    setpoints = peer.create_publisher(FullStateSetpoint, "/uas_1/setpoint", STATE_QOS)
    intended = peer.create_publisher(LookAhead, "/uas_1/intended", STATE_QOS)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(sim)
    executor.add_node(peer)
    ts = 0.1 * np.arange(41)
    states = np.column_stack([0.5 * ts, 0 * ts, 1 + 0 * ts, 0.5 + 0 * ts, 0 * ts, 0 * ts])
    la = make_lookahead(
        uas_id=1,
        priority=1,
        sequence=1,
        source=1,
        t0=0.0,
        dt=0.1,
        rho=0.1,
        validity=0.5,
        states=states,
        tube_centers=states[:, 0:3],
        frame_id="map",
        stamp=Time(),
    )
    try:
        assert spin_until(executor, lambda: setpoints.get_subscription_count() > 0, 10.0)
        setpoints.publish(_setpoint((0.0, 0.0, 1.0)))
        assert spin_until(executor, lambda: sim.take_setpoints() or sim.received[0] == 1, 10.0)
        if mode != "hold":
            assert spin_until(executor, lambda: intended.get_subscription_count() > 0, 10.0)
            intended.publish(la)

            def held() -> bool:
                sim.follow_intended()  # takes it (polled); at t = 0 nothing is overdue
                return sim._intended[0] is not None

            assert spin_until(executor, held, 10.0)
        for i in range(40):  # 1 s of odometry periods
            if mode == "track" and i % 4 == 0:  # the stream goes on, at rest
                setpoints.publish(_setpoint((0.0, 0.0, 1.0)))
                count = 2 + i // 4
                assert spin_until(
                    executor, lambda c=count: sim.take_setpoints() or sim.received[0] == c, 10.0
                )
            sim.step()
        x = sim.world.positions[0, 0]
        if mode == "follow":
            assert sim.followed[0] > 30  # every period from 0.1 s on
            assert abs(x - 0.5) < 0.1  # on the look-ahead (tracking lags a few cm)
        elif mode == "track":
            assert sim.followed[0] >= 40 and sim.received[0] == 11  # every period
            assert abs(x - 0.5) < 0.1
        else:
            assert sim.followed[0] == 0
            assert abs(x) < 0.05
    finally:
        executor.shutdown(timeout_sec=1.0)
        for n in (sim, peer):
            n.destroy_node()
