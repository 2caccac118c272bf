"""The planner node over DDS (in this process, a private context): when step 0 is flown."""

from __future__ import annotations

import time

import numpy as np
import pytest
from l2f_interfaces.msg import MissionPlan
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from l2f_core.min_jerk import rest_to_rest
from l2f_planner.nodes.planner_node import PLAN_QOS, PlannerNode

pytestmark = pytest.mark.nodes


def _plan_file(path) -> str:
    p1, v1 = rest_to_rest([0.0, 0.0, 1.0], [1.0, 0.0, 1.0], 2.0, 0.1)
    p2, v2 = rest_to_rest([1.0, 0.0, 1.0], [0.0, 0.0, 1.0], 2.0, 0.1)
    np.savez(
        path,
        dt=np.float64(0.1),
        uas_ids=np.array([1, 2]),
        positions=np.stack([p1, p2]),
        velocities=np.stack([v1, v2]),
        rho=np.array([0.05, 0.06]),
    )
    return str(path)


def _planner(context, plan_file: str, uas_id: int, ns: str = "", **params) -> PlannerNode:
    overrides = [Parameter("uas_id", value=uas_id), Parameter("plan_file", value=plan_file)]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return PlannerNode(
        context=context, namespace=ns or f"/uas_{uas_id}", parameter_overrides=overrides
    )


def _t0(msg: MissionPlan) -> float:
    return msg.t0.sec + msg.t0.nanosec * 1e-9


def test_planners_started_apart_share_the_start_time_and_stay_latched(
    tmp_path, rclpy_context, spin_until
):
    path = _plan_file(tmp_path / "plan.npz")
    start = time.time() + 30.0
    first = _planner(rclpy_context, path, 1, start_time_s=start, start_delay_s=5.0)
    time.sleep(0.3)  # the second planner starts later: with a delay only, its t0 would too
    second = _planner(rclpy_context, path, 2, start_time_s=start)
    alone_started = time.time()
    alone = _planner(rclpy_context, path, 1, ns="/solo", start_delay_s=4.0)
    late = Node("late_subscriber", context=rclpy_context)  # created after every publish
    plans: dict[str, MissionPlan] = {}
    for ns in ("/uas_1", "/uas_2"):
        late.create_subscription(
            MissionPlan, f"{ns}/plan", lambda m, ns=ns: plans.setdefault(ns, m), PLAN_QOS
        )
    executor = SingleThreadedExecutor(context=rclpy_context)
    for node in (first, second, late):
        executor.add_node(node)
    try:
        assert spin_until(executor, lambda: len(plans) == 2, 10.0), sorted(plans)
        assert _t0(plans["/uas_1"]) == pytest.approx(start, abs=1e-6)
        assert _t0(plans["/uas_2"]) == pytest.approx(start, abs=1e-6)
        assert len(plans["/uas_2"].positions) == 21 and plans["/uas_2"].rho == 0.06
        # Without a start time, step 0 is the node's start + start_delay_s.
        own = []
        late.create_subscription(MissionPlan, "/solo/plan", own.append, PLAN_QOS)
        executor.add_node(alone)
        assert spin_until(executor, lambda: own, 10.0)
        assert _t0(own[0]) == pytest.approx(alone_started + 4.0, abs=1.0)
    finally:
        for node in (first, second, alone, late):
            node.destroy_node()


@pytest.mark.parametrize(
    ("name", "value"),
    [("start_time_s", -1.0), ("start_time_s", float("nan")), ("start_delay_s", -0.5)],
)
def test_a_bad_start_time_or_delay_is_refused_naming_it(tmp_path, rclpy_context, name, value):
    path = _plan_file(tmp_path / "plan.npz")
    with pytest.raises(ValueError, match=name):
        _planner(rclpy_context, path, 1, **{name: value})
