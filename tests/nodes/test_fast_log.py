"""``fast_log.log_line``: event lines reach the console and /rosout as rclpy's would, with
the call site they name, and below the logger's threshold nothing is written."""

from __future__ import annotations

import pytest
from rcl_interfaces.msg import Log
from rclpy.executors import SingleThreadedExecutor
from rclpy.logging import LoggingSeverity
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from l2f_core.ros.fast_log import log_line

pytestmark = pytest.mark.nodes


def test_log_line_reaches_console_and_rosout_with_its_call_site(rclpy_context, capfd, spin_until):
    node = Node("talker", namespace="/uas_7", context=rclpy_context)
    listener = Node("listener", context=rclpy_context)
    logs = []
    qos = QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
    )
    listener.create_subscription(Log, "/rosout", logs.append, qos)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    executor.add_node(listener)
    try:
        assert spin_until(executor, lambda: listener.count_publishers("/rosout") > 0)
        spin_until(executor, lambda: False, 0.5)  # the rosout publisher matched
        logger = node.get_logger()
        assert log_line(logger, LoggingSeverity.WARN, "peer_expired (peer 3)", "_emit", "x.py", 9)
        logger.set_level(LoggingSeverity.WARN)
        assert not log_line(logger, LoggingSeverity.INFO, "hidden line", "_emit", "x.py")
        assert spin_until(executor, lambda: any("peer_expired" in m.msg for m in logs))
    finally:
        node.destroy_node()
        listener.destroy_node()
    line = next(m for m in logs if "peer_expired" in m.msg)
    assert (line.level, line.name, line.function, line.file, line.line) == (
        Log.WARN,
        "uas_7.talker",
        "_emit",
        "x.py",
        9,
    )
    assert not any("hidden line" in m.msg for m in logs)
    out = capfd.readouterr()
    console = out.err + out.out
    assert "[WARN]" in console and "[uas_7.talker]: peer_expired (peer 3)" in console
    assert "hidden line" not in console
