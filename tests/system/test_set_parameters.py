"""Parameters set on a running CA-MPC node take effect or are refused, never ignored.

Starts one real ``ca_mpc_node`` process on a private ROS domain and talks to it from this
test process through the real ``rcl_interfaces`` services (``/uas_1/ca_mpc/set_parameters``,
``get_parameters``, ``describe_parameters``), as ``ros2 param set`` does:

* a dynamic parameter (``service_timeout_s``) is accepted, reads back, and the node applies
  it at its next cycle (its log says so);
* a dynamic parameter out of its range (0) is refused with a reason naming it and the
  value, and a read-only one (``delta``) is refused naming it; neither changes;
* the descriptors carry the table's range, unit and read-only flag.
"""

from __future__ import annotations

import time

import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from l2f_sim.launcher import NodeSpec, ProcessGroup

pytestmark = pytest.mark.system

NODE = "/uas_1/ca_mpc"


def _double(name: str, value: float) -> Parameter:
    return Parameter(
        name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    )


def _call(executor, client, request, timeout_s: float = 10.0, attempts: int = 1):
    # A request sent while the reply path is still being matched (discovery) can go
    # unanswered: the first call of the test is sent again.
    for _ in range(attempts):
        future = client.call_async(request)
        executor.spin_until_future_complete(future, timeout_sec=timeout_s)
        if future.done():
            return future.result()
        client.remove_pending_request(future)
    raise AssertionError(f"{client.srv_name}: no answer within {timeout_s} s, {attempts} tries")


def _set(executor, client, parameter: Parameter):
    return _call(executor, client, SetParameters.Request(parameters=[parameter])).results[0]


def _get(executor, client, name: str, attempts: int = 1) -> float:
    request = GetParameters.Request(names=[name])
    return _call(executor, client, request, attempts=attempts).values[0].double_value


def test_a_running_node_applies_or_refuses_each_parameter_set(tmp_path, ros_env, rclpy_context):
    spec = NodeSpec("l2f_deconflict", "ca_mpc_node", "/uas_1", {"uas_id": 1})
    probe = Node("set_parameters_probe", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(probe)
    set_client = probe.create_client(SetParameters, f"{NODE}/set_parameters")
    get_client = probe.create_client(GetParameters, f"{NODE}/get_parameters")
    describe_client = probe.create_client(DescribeParameters, f"{NODE}/describe_parameters")
    try:
        with ProcessGroup(env=ros_env, log_dir=tmp_path / "logs") as group:
            group.start(spec)
            (log,) = (tmp_path / "logs").glob("*.log")  # the node's stdout and stderr
            deadline = time.monotonic() + 60.0
            while not set_client.service_is_ready() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.1)
                assert not group.check(), group.check()
            assert set_client.wait_for_service(timeout_sec=5.0), "no set_parameters service"
            assert get_client.wait_for_service(timeout_sec=5.0)
            assert _get(executor, get_client, "service_timeout_s", 3) == pytest.approx(0.05)

            # Dynamic: accepted, read back, applied at the next cycle.
            result = _set(executor, set_client, _double("service_timeout_s", 0.2))
            assert result.successful, result.reason
            assert _get(executor, get_client, "service_timeout_s") == pytest.approx(0.2)
            deadline = time.monotonic() + 10.0
            applied = "parameters applied: service_timeout_s = 0.2"
            while time.monotonic() < deadline:
                if applied in log.read_text():
                    break
                executor.spin_once(timeout_sec=0.1)
            assert applied in log.read_text(), log.read_text()[-2000:]

            # Dynamic, out of range: refused naming the parameter and the value.
            result = _set(executor, set_client, _double("service_timeout_s", 0.0))
            assert not result.successful
            assert "service_timeout_s must be finite and > 0, got 0.0" in result.reason
            assert _get(executor, get_client, "service_timeout_s") == pytest.approx(0.2)

            # Read-only: refused naming it, unchanged.
            result = _set(executor, set_client, _double("delta", 0.3))
            assert not result.successful and "delta" in result.reason, result.reason
            assert _get(executor, get_client, "delta") == pytest.approx(0.1)

            request = DescribeParameters.Request(names=["service_timeout_s", "delta"])
            timeout, delta = _call(executor, describe_client, request).descriptors
            assert not timeout.read_only and delta.read_only
            assert timeout.floating_point_range[0].from_value == 0.0
            assert "[s, wall]" in timeout.description and "[m]" in delta.description
            assert timeout.additional_constraints == "finite and > 0"
            assert not group.check(), group.check()
    finally:
        probe.destroy_node()
