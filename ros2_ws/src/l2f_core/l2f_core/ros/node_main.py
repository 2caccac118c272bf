"""The one ``main()`` every L2F node executable shares: init, build, spin, clean shutdown."""

from __future__ import annotations

import faulthandler
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from l2f_core.ros.executors import spin_nodes

CLEANUP_DEADLINE_S = 5.0
"""Longest a node process may take to destroy its nodes and shut down [s, wall]."""


@contextmanager
def exit_if_stuck(seconds: float = CLEANUP_DEADLINE_S) -> Iterator[None]:
    """End the process (tracebacks on stderr, exit status 1) if the block runs longer.

    Fast DDS can spin forever in ``destroy_participant`` (inside
    ``DomainParticipant::set_listener``) when a node is destroyed after SIGTERM: a
    broadcast node orphaned by a killed launcher kept 75 % of a core for 10 minutes,
    holding the GIL. ``faulthandler``'s watchdog is a C thread, so it fires anyway.
    """
    faulthandler.dump_traceback_later(seconds, exit=True)
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()


def _spin_one(node: Node) -> None:
    spin_nodes([node])


def run_node(
    make_node: Callable[[], Node], args=None, spin: Callable[[Node], None] = _spin_one
) -> None:
    """Run ``make_node()`` with ``spin(node)`` until Ctrl-C or shutdown, then clean up.

    The default spin is :func:`l2f_core.ros.executors.spin_nodes` (one
    single-threaded executor; ``L2F_EXECUTOR`` chooses another).

    The node is always destroyed (so files it holds, such as a bag, are closed) and the
    context shut down, whichever way the spin ends; a clean-up stuck in the middleware
    ends the process after :data:`CLEANUP_DEADLINE_S` (:func:`exit_if_stuck`).
    """
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        with exit_if_stuck():
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
