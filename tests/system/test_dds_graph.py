"""Real DDS between real processes: plans -> look-aheads -> conflict detection -> CR-S service.

Starts the installed executables of two packages (l2f_planner's planner_node, l2f_deconflict's
trajectory_broadcast_node and conflict_resolution_server) as separate processes on a private
ROS domain, then, from this test process, subscribes to the look-aheads and events and calls
the ResolveConflict service, asserting on the content received.
"""

from __future__ import annotations

import copy
from dataclasses import replace

import numpy as np
import pytest
from l2f_interfaces.msg import Event, LookAhead
from l2f_interfaces.srv import ResolveConflict
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from l2f_core.min_jerk import rest_to_rest
from l2f_core.model import DoubleIntegrator
from l2f_core.ros.qos import LOOKAHEAD_QOS, PROTOCOL_QOS
from l2f_deconflict.lookahead import Window, resample
from l2f_deconflict.nodes.conversions import (
    case_from_lookaheads,
    lookahead_states,
    make_lookahead,
    time_to_seconds,
)
from l2f_deconflict.registry import make_policy
from l2f_sim.fleet import FleetConfig, fleet_node_specs
from l2f_sim.launcher import ProcessGroup

pytestmark = pytest.mark.system

DT = 0.1
DELTA = 0.1


def _headon_plan(path) -> dict:
    """Two UAS flying head-on along x for 6 s, meeting in the middle: a plan file."""
    p1, v1 = rest_to_rest([0.0, 0.0, 1.0], [2.0, 0.02, 1.0], 6.0, DT)
    p2, v2 = rest_to_rest([2.0, 0.0, 1.0], [0.0, -0.02, 1.0], 6.0, DT)
    plan = dict(
        dt=np.float64(DT),
        uas_ids=np.array([1, 2], dtype=np.int64),
        positions=np.stack([p1, p2]),
        velocities=np.stack([v1, v2]),
        rho=np.array([0.06, 0.07]),
        plan_time_s=np.zeros(2),
    )
    np.savez(path, **plan)
    return plan


def test_lookaheads_conflicts_and_service_over_dds(tmp_path, ros_env, rclpy_context, spin_until):
    plan = _headon_plan(tmp_path / "plan.npz")
    specs = fleet_node_specs(
        str(tmp_path / "plan.npz"),
        [1, 2],
        FleetConfig(policy="greedy", delta=DELTA),
    )
    assert {s.executable for s in specs} == {
        "conflict_resolution_server",
        "planner_node",
        "trajectory_broadcast_node",
    }

    node = Node("system_test_probe", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    lookaheads: dict[int, LookAhead] = {}  # the latest of each UAS
    first: dict[int, LookAhead] = {}

    def on_lookahead(msg: LookAhead) -> None:
        lookaheads[msg.uas_id] = msg
        first.setdefault(msg.uas_id, msg)

    events: list[Event] = []
    node.create_subscription(LookAhead, "/l2f/lookahead", on_lookahead, LOOKAHEAD_QOS)
    node.create_subscription(Event, "/l2f/events", events.append, PROTOCOL_QOS)
    client = node.create_client(ResolveConflict, "/l2f/resolve_conflict")

    planners = [s for s in specs if s.executable == "planner_node"]
    with ProcessGroup(env=ros_env, log_dir=tmp_path / "logs") as group:
        # The planners last, with one start time: slow start-ups must not eat the lead.
        for spec in specs:
            if spec not in planners:
                group.start(spec)
        assert client.wait_for_service(timeout_sec=60.0), f"exited: {group.check()}"
        assert spin_until(
            executor,
            lambda: all(node.count_subscribers(f"/uas_{u}/plan") == 1 for u in (1, 2)),
            60.0,
        ), f"exited: {group.check()}"
        start = node.get_clock().now().nanoseconds * 1e-9 + 3.0
        for spec in planners:
            group.start(replace(spec, parameters={**spec.parameters, "start_time_s": start}))
        assert spin_until(executor, lambda: len(lookaheads) == 2, 30.0), (
            f"look-aheads heard from {sorted(lookaheads)}; exited: {group.check()}"
        )

        # Content of a look-ahead: the plan's states from its first step on, N = 40 steps.
        for uas, msg in first.items():
            row = uas - 1
            states = lookahead_states(msg)
            assert states.shape == (41, 6)
            assert msg.rho == pytest.approx(plan["rho"][row])
            assert msg.dt == pytest.approx(DT)
            k0 = int(np.argmin(np.abs(plan["positions"][row][:, 0] - states[0, 0])))
            np.testing.assert_allclose(
                states[:, 0:3], plan["positions"][row][k0 : k0 + 41], atol=1e-12
            )

        # The broadcast nodes see the head-on conflict; only UAS 1 (lower priority) asks.
        assert spin_until(executor, lambda: any(e.code == "decisions" for e in events), 30.0), (
            f"events: {[(e.uas_id, e.code, e.detail) for e in events]}"
        )
        detected = [e for e in events if e.code == "conflict_detected"]
        assert detected and all((e.uas_id, e.peer_id) == (1, 2) for e in detected)
        assert all(e.value < DELTA for e in detected)

        # This process calls the service itself with two aligned look-aheads.
        low, high = lookaheads[1], lookaheads[2]
        t0 = time_to_seconds(low.t0)
        high_states = resample(
            Window(time_to_seconds(high.t0), high.dt, lookahead_states(high), 0), t0, DT, 40
        )
        common = dict(
            sequence=0,
            source=0,
            t0=t0,
            dt=DT,
            validity=0.5,
            tube_centers=None,
            frame_id="map",
            stamp=low.header.stamp,
        )
        request = ResolveConflict.Request(delta=DELTA, policy="greedy")
        request.low = make_lookahead(
            uas_id=1, priority=1, rho=low.rho, states=lookahead_states(low), **common
        )
        request.high = make_lookahead(
            uas_id=2, priority=2, rho=high.rho, states=high_states, **common
        )
        future = client.call_async(request)
        assert spin_until(executor, future.done, 10.0)
        response = future.result()
        assert response.success, response.message
        assert response.policy == "greedy"
        assert response.compute_time_s > 0.0
        case = case_from_lookaheads(request.low, request.high, DELTA)
        expected = make_policy("greedy", DoubleIntegrator(dt=DT)).decide(case)
        assert list(response.decisions) == [int(d) for d in expected]

        # A malformed request is refused with the field named, and the server keeps serving.
        bad = ResolveConflict.Request(
            delta=DELTA, low=copy.deepcopy(request.low), high=request.high
        )
        bad.low.positions[3 * 3 + 1] = float("nan")  # step 3, y (flat row-major)
        future = client.call_async(bad)
        assert spin_until(executor, future.done, 10.0)
        assert not future.result().success
        assert "low.positions[3]" in future.result().message
        future = client.call_async(request)
        assert spin_until(executor, future.done, 10.0)
        assert future.result().success

        assert group.check() == [], "a node process died during the test"
    executor.remove_node(node)
    node.destroy_node()
