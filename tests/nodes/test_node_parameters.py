"""Each node refuses a bad parameter at start-up naming it, and drops malformed input.

The values are those that would otherwise break a node later or silently: a broadcast node
with ``horizon_steps`` 0 (it would die at its first plan), a CA-MPC node with ``rate_hz``
inf (a timer of period 0 busy-loops), a simulator with ``lockstep_timeout_s`` NaN (it would
step on without waiting), an unknown LP backend; every refusal names the parameter.
"""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from l2f_interfaces.srv import ResolveConflict
from rclpy.parameter import Parameter

from l2f_core.min_jerk import rest_to_rest
from l2f_deconflict.nodes.ca_mpc_node import CaMpcNode
from l2f_deconflict.nodes.conflict_resolution_server import ConflictResolutionServer
from l2f_deconflict.nodes.conversions import make_lookahead
from l2f_deconflict.nodes.trajectory_broadcast_node import TrajectoryBroadcastNode
from l2f_sim.nodes.simulator_node import SimulatorNode

pytestmark = pytest.mark.nodes

NAN, INF = float("nan"), float("inf")


def _params(**values) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


@pytest.mark.parametrize(
    ("node", "values", "match"),
    [
        (TrajectoryBroadcastNode, {"horizon_steps": 0}, "horizon_steps must be >= 1, got 0"),
        (TrajectoryBroadcastNode, {"rate_hz": 0.0}, "rate_hz must be finite and > 0, got 0.0"),
        (TrajectoryBroadcastNode, {"validity_s": NAN}, "validity_s must be finite and > 0"),
        (TrajectoryBroadcastNode, {"delta": -1.0}, "delta must be finite and > 0, got -1.0"),
        (CaMpcNode, {"rate_hz": INF}, "rate_hz must be finite and > 0, got inf"),
        (CaMpcNode, {"service_timeout_s": NAN}, "service_timeout_s must be finite and > 0"),
        (CaMpcNode, {"backend": "bogus"}, "backend must be one of osqp, highs, got 'bogus'"),
        (ConflictResolutionServer, {"policy": "bogus"}, "parameter policy: unknown policy"),
        (
            ConflictResolutionServer,
            {"fallback_policy": "nope"},
            "parameter fallback_policy: unknown policy",
        ),
    ],
)
def test_a_bad_parameter_is_refused_naming_it(rclpy_context, node, values, match):
    with pytest.raises(ValueError, match=match):
        node(context=rclpy_context, parameter_overrides=_params(**values))


@pytest.mark.parametrize(
    ("values", "match"),
    [
        ({"odom_rate_hz": 0}, "odom_rate_hz must be > 0, got 0"),
        ({"lockstep_timeout_s": NAN}, "lockstep_timeout_s must be > 0, got nan"),
        ({"duration_s": NAN}, "duration_s must be >= 0, got nan"),
    ],
)
def test_a_bad_simulator_parameter_is_refused_naming_it(rclpy_context, values, match):
    one = {"vehicle_ids": [1], "initial_positions": [0.0, 0.0, 1.0]}
    with pytest.raises(ValueError, match=match):
        SimulatorNode(context=rclpy_context, parameter_overrides=_params(**one, **values))


def _lookahead(uas_id: int, **fields):
    p, v = rest_to_rest([0.0, 0.0, 1.0], [1.0, 0.0, 1.0], 4.0, 0.1)
    states = np.hstack([p, v])
    base = dict(t0=0.0, dt=0.1, rho=0.1, validity=0.5) | fields
    return make_lookahead(
        uas_id=uas_id, priority=uas_id, sequence=1, source=0, states=states,
        tube_centers=p, frame_id="map", stamp=Time(), **base,
    )  # fmt: skip


def test_the_broadcast_node_relays_and_hears_only_valid_look_aheads(rclpy_context):
    node = TrajectoryBroadcastNode(context=rclpy_context, parameter_overrides=_params(uas_id=1))
    try:
        node._on_intended(_lookahead(1, dt=-1.0))  # its CA-MPC node's, malformed: not relayed
        assert node._intended is None
        node._on_intended(_lookahead(1))
        assert node._intended is not None
        node._on_lookahead(_lookahead(2, validity=NAN))  # a peer's: never expired otherwise
        assert len(node._peers) == 0
        node._on_lookahead(_lookahead(2))
        assert [u for u, _ in node._peers.items()] == [2]
    finally:
        node.destroy_node()


def test_the_service_says_why_a_fallback_answered(rclpy_context):
    server = ConflictResolutionServer(context=rclpy_context)
    try:
        low, high = _lookahead(1), _lookahead(2)
        request = ResolveConflict.Request(low=low, high=high, delta=0.1, policy="bogus")
        response = server._on_request(request, ResolveConflict.Response())
        assert response.success and response.policy == "greedy"
        assert "policy 'bogus' failed (unknown policy" in response.message
        request.policy = "greedy"
        response = server._on_request(request, ResolveConflict.Response())
        assert response.success and response.message == ""
    finally:
        server.destroy_node()


def test_the_planner_node_refuses_a_plan_it_cannot_publish(tmp_path):
    from l2f_planner.nodes.planner_node import load_plan_row

    good = {
        "dt": np.float64(0.1),
        "uas_ids": np.array([1]),
        "positions": np.zeros((1, 3, 3)),
        "velocities": np.zeros((1, 3, 3)),
        "rho": np.array([0.1]),
    }
    for change, match in (
        ({"dt": np.float64(NAN)}, "dt must be finite and > 0, got nan"),
        ({"rho": np.array([NAN])}, r"rho\[0\] must be finite, got nan"),
        ({"positions": np.zeros((1, 1, 3))}, "needs >= 2 states with as many velocities"),
    ):
        np.savez(tmp_path / "p.npz", **(good | change))
        with pytest.raises(ValueError, match=match):
            load_plan_row(str(tmp_path / "p.npz"), 1)
    np.savez(tmp_path / "p.npz", **good)
    assert load_plan_row(str(tmp_path / "p.npz"), 1)["rho"] == 0.1


def test_nan_odometry_is_an_event_not_only_a_log_line(rclpy_context):
    from nav_msgs.msg import Odometry

    node = CaMpcNode(context=rclpy_context, parameter_overrides=_params(decide_onboard=True))
    try:
        bad = Odometry()
        bad.pose.pose.position.x = NAN
        for _ in range(3):  # a bad stream is 40 a second: one event, every sample counted
            node._on_odom(bad)
        assert node.counts["bad_odom"] == 3 and node.counts["bad_input"] == 1
    finally:
        node.destroy_node()
