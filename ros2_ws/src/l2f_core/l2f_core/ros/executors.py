"""The executor every L2F node process spins: single-threaded, one per process.

Why: rclpy's multi-threaded executor rebuilds its wait set in Python on every wake-up and
hands each callback to a thread pool; in a composed UAS process of an 8-UAS fleet that
bookkeeping took more CPU than the nodes' own work. Our nodes need no second thread: the
one callback that waits (the CA-MPC cycle asking the conflict-resolution service) has its
client on a side node with a thread of its own (:class:`ServiceClientThread`).

``L2F_EXECUTOR=events`` selects ``rclpy.experimental.EventsExecutor`` (C++ dispatch,
rclpy >= 7.1 on Jazzy) instead. It is not the default: it costs less CPU per callback but
separates worse, because it runs each callback the moment its message arrives, which
changes the order of look-aheads, cycles and exchanges. With ``./l2f sim circle_swap --set
n=16 --compose --uas-per-host 8 --no-viz`` it used 1.46-1.54 cores against 1.79-1.88 of the
single-threaded executor, but missed 61-345 of 960 setpoint cycles against 16 and lost delta
in 1 of 2 runs. :func:`spin_until_shutdown`
spins in short slices until the context shuts down, because ``EventsExecutor.spin()`` of
rclpy 7.1.5 does not return on SIGINT/SIGTERM (and then keeps a core busy).
"""

from __future__ import annotations

import os
import threading

import rclpy
from rclpy.executors import (
    Executor,
    ExternalShutdownException,
    ShutdownException,
    SingleThreadedExecutor,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

EXECUTOR_ENV = "L2F_EXECUTOR"
"""Environment variable choosing the executor: ``single`` (default) or ``events``."""

_SLICE_S = 0.2
"""Longest single spin [s]: how soon a shutdown is noticed."""


def executor_kind() -> str:
    """``events`` or ``single``: what :func:`make_executor` builds here."""
    want = os.environ.get(EXECUTOR_ENV, "single").strip().lower() or "single"
    if want not in ("events", "single"):
        raise ValueError(f"{EXECUTOR_ENV} must be 'events' or 'single', got {want!r}")
    if want == "events":
        try:
            from rclpy.experimental import EventsExecutor  # noqa: F401
        except ImportError:
            return "single"
    return want


def make_executor(context=None) -> Executor:
    """A new executor of :func:`executor_kind`."""
    if executor_kind() == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def spin_until_shutdown(executor: Executor, context=None, stop: threading.Event | None = None):
    """Spin ``executor`` until its context shuts down or ``stop`` is set.

    Shutdown: Ctrl-C, SIGTERM, or a node's own call (the simulator at its end).
    """
    while rclpy.ok(context=context) and not (stop is not None and stop.is_set()):
        if not spin_once_or_end(executor, _SLICE_S, context):
            return


def spin_once_or_end(executor: Executor, timeout_sec: float, context=None) -> bool:
    """``executor.spin_once(timeout_sec)``; False when a shutdown caught it mid-spin.

    A shutdown between a caller's ``ok()`` check and the wait makes rclpy fail to build its
    wait set (RCLError) or to take a message ("Unable to convert call argument"): that is
    an end, not an error. Any other failure still raises.
    """
    try:
        executor.spin_once(timeout_sec=timeout_sec)
    except RuntimeError:
        if rclpy.ok(context=context):
            raise
        return False
    return True


def spin_nodes(nodes, context=None) -> None:
    """Spin ``nodes`` on one executor until shutdown."""
    executor = make_executor(context)
    for node in nodes:
        executor.add_node(node)
    try:
        spin_until_shutdown(executor, context)
    finally:
        executor.shutdown()


class ServiceClientThread:
    """A service client on a side node, spun by its own executor on a daemon thread.

    A callback of the main executor may then wait (with a timeout) for the answer of
    ``call_async`` without blocking the executor that delivers it. The side node is
    named ``<owner's name>_client`` in the owner's namespace.
    """

    def __init__(self, owner: Node, srv_type, service: str) -> None:
        self.node = Node(
            f"{owner.get_name()}_client",
            namespace=owner.get_namespace(),
            context=owner.context,
            start_parameter_services=False,
            # A client needs no clock: without this, a global use_sim_time gives the side
            # node a /clock subscription (40 Hz of wake-ups for nothing).
            parameter_overrides=[Parameter("use_sim_time", value=False)],
        )
        self.client = self.node.create_client(srv_type, service)
        self._stop = threading.Event()
        self._executor = SingleThreadedExecutor(context=owner.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(
            target=self._spin, name=f"{owner.get_name()}-client", daemon=True
        )
        self._thread.start()

    def _spin(self) -> None:
        try:
            spin_until_shutdown(self._executor, self.node.context, self._stop)
        except (ExternalShutdownException, ShutdownException):
            pass

    def destroy(self) -> None:
        """Stop the thread and its executor, then destroy the side node."""
        self._stop.set()
        self._thread.join(timeout=2.0 * _SLICE_S + 1.0)
        self._executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
