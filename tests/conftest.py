"""Shared fixtures: an isolated ROS domain per test, a private rclpy context, a spin helper."""

from __future__ import annotations

import itertools
import os
import time

import pytest

_DOMAINS = itertools.count()


@pytest.fixture
def ros_domain_id() -> int:
    """A ROS_DOMAIN_ID no other test of this run (or a parallel run) uses at the same time."""
    # 101..200, spread by pid so two concurrent pytest runs rarely collide.
    return 101 + (os.getpid() * 7 + next(_DOMAINS)) % 100


@pytest.fixture
def ros_env(ros_domain_id: int) -> dict:
    """Environment for node processes: this test's domain, DDS kept on this host."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(ros_domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture
def rclpy_context(ros_domain_id: int):
    """A private rclpy context on this test's domain, shut down afterwards."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=ros_domain_id)
    try:
        yield context
    finally:
        context.try_shutdown()


def _spin_until(executor, predicate, timeout_s: float = 10.0, period_s: float = 0.05) -> bool:
    """Spin ``executor`` until ``predicate()`` holds (True) or ``timeout_s`` passes (False)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=period_s)
        if predicate():
            return True
    return False


@pytest.fixture
def spin_until():
    """``spin_until(executor, predicate, timeout_s=10, period_s=0.05) -> bool``."""
    return _spin_until
