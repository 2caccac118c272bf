"""The one ``main()`` every L2F node executable shares: init, build, spin, clean shutdown."""

from __future__ import annotations

from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from l2f_deconflict.nodes.executors import spin_nodes


def _spin_one(node: Node) -> None:
    spin_nodes([node])


def run_node(
    make_node: Callable[[], Node], args=None, spin: Callable[[Node], None] = _spin_one
) -> None:
    """Run ``make_node()`` with ``spin(node)`` until Ctrl-C or shutdown, then clean up.

    The default spin is :func:`l2f_deconflict.nodes.executors.spin_nodes` (one
    single-threaded executor; ``L2F_EXECUTOR`` chooses another).

    The node is always destroyed (so files it holds, such as a bag, are closed) and the
    context shut down, whichever way the spin ends.
    """
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
