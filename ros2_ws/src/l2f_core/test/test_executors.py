"""The nodes' executor: selection, and a callback that waits for a service answer."""

from __future__ import annotations

import os
import threading
import time

import pytest

rclpy = pytest.importorskip("rclpy")

from rcl_interfaces.srv import GetParameters  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402

from l2f_core.ros.executors import (  # noqa: E402
    EXECUTOR_ENV,
    ServiceClientThread,
    executor_kind,
    make_executor,
    spin_until_shutdown,
)


def test_executor_choice_follows_the_environment(monkeypatch):
    monkeypatch.setenv(EXECUTOR_ENV, "single")
    assert executor_kind() == "single"
    monkeypatch.setenv(EXECUTOR_ENV, "threads")
    with pytest.raises(ValueError, match=f"{EXECUTOR_ENV} must be 'events' or 'single'"):
        executor_kind()
    monkeypatch.delenv(EXECUTOR_ENV)
    assert executor_kind() == "single"
    monkeypatch.setenv(EXECUTOR_ENV, "events")
    assert executor_kind() in ("events", "single")  # single where rclpy lacks it


@pytest.mark.parametrize("kind", ["events", "single"])
def test_a_callback_can_wait_for_a_service_answered_through_the_client_thread(kind, monkeypatch):
    monkeypatch.setenv(EXECUTOR_ENV, kind)
    context = Context()
    rclpy.init(context=context, domain_id=100 + os.getpid() % 50)
    stop = threading.Event()
    try:
        # The server stands for another process: its own executor, its own thread.
        server = Node("server", context=context)
        server.declare_parameter("answer", 42)
        server_exec = SingleThreadedExecutor(context=context)
        server_exec.add_node(server)
        server_thread = threading.Thread(
            target=spin_until_shutdown, args=(server_exec, context, stop), daemon=True
        )
        server_thread.start()
        owner = Node("owner", context=context)
        side = ServiceClientThread(owner, GetParameters, "/server/get_parameters")
        assert side.client.wait_for_service(timeout_sec=10.0)
        result = {}

        def on_timer() -> None:  # blocks the owner's single-threaded executor while it waits
            if result:
                return
            done = threading.Event()
            future = side.client.call_async(GetParameters.Request(names=["answer"]))
            future.add_done_callback(lambda _f: done.set())
            result["answered"] = done.wait(5.0)
            if result["answered"]:
                result["value"] = future.result().values[0].integer_value

        owner.create_timer(0.05, on_timer)
        executor = make_executor(context)
        executor.add_node(owner)
        deadline = time.monotonic() + 15.0
        while not result and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert result == {"answered": True, "value": 42}
        side.destroy()
        assert not side._thread.is_alive()
        executor.shutdown()
        owner.destroy_node()
        stop.set()
        server_thread.join(timeout=5.0)
    finally:
        stop.set()
        rclpy.try_shutdown(context=context)


class _FailsOnce:
    """Stands in for an executor caught by a shutdown between the loop's check and its
    wait (a race no test can time): rclpy then raises RCLError building the wait set."""

    def __init__(self, context, shut_down: bool) -> None:
        self._context, self._shut_down = context, shut_down

    def spin_once(self, timeout_sec=None) -> None:
        from rclpy._rclpy_pybind11 import RCLError

        if self._shut_down:
            self._context.try_shutdown()
        raise RCLError("failed to initialize wait set: the given context is not valid")


def test_a_shutdown_during_a_spin_ends_it_and_any_other_error_still_raises():
    context = Context()
    rclpy.init(context=context, domain_id=100 + os.getpid() % 50)
    try:
        with pytest.raises(RuntimeError, match="failed to initialize wait set"):
            spin_until_shutdown(_FailsOnce(context, shut_down=False), context)
        spin_until_shutdown(_FailsOnce(context, shut_down=True), context)  # returns
        assert not rclpy.ok(context=context)
    finally:
        context.try_shutdown()
