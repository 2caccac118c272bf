"""One process for one UAS or several: their planner, trajectory-broadcast and CA-MPC nodes.

The same node classes as the three executables ``planner_node``,
``trajectory_broadcast_node`` and ``ca_mpc_node`` (what ``ros2 run`` starts one by one),
composed the way a ROS 2 component container composes C++ nodes: one process, one DDS
participant, one executor (:mod:`l2f_core.ros.executors`).

One UAS (``ros2 run l2f_sim uas_host --ros-args -r __ns:=/uas_1 -p uas_id:=1 -p
plan_file:=plan.npz``): the command line is shared, so ``-r __ns:=/uas_<id>`` and ``-p
...`` give every node the namespace and the parameters it declares (``uas_id``,
``delta`` and ``horizon_steps`` mean the same to all three). A UAS then costs one Python
interpreter waking on ``/clock`` instead of three.

Several UAS (``ros2 run l2f_sim uas_host --uas-ids 1,2,3 --ros-args -p plan_file:=plan.npz
...``, no ``__ns`` remap): the nodes of UAS i live in ``/uas_<i>`` with ``uas_id`` i, the
other ``-p`` parameters are shared. What a fleet of n UAS costs grows with n^2 through
the look-aheads (every UAS hears every other at 10 Hz), so the host also shares what the
UAS of one process can share:

* one subscription to the shared look-ahead topic
  (:class:`~l2f_deconflict.nodes.lookahead_hub.LookAheadHub`): each message is taken and
  decoded once per process instead of twice per UAS;
* one ``/clock`` subscription: with ``use_sim_time`` every node is built on sim time,
  then its clock is handed to the host node's time source instead of a subscription of
  its own (the nodes' parameter ``use_sim_time`` then reads false; their clocks, and
  timers, still run on ``/clock``).

The host node itself is ``/l2f_hosts/uas_host_<first id>``.
"""

from __future__ import annotations

import argparse
import sys

import rclpy
from rclpy.executors import ExternalShutdownException


def parse_uas_ids(text: str) -> list[int]:
    """``"1,2,3"`` -> [1, 2, 3]; ids must be distinct and > 0."""
    try:
        ids = [int(t) for t in text.split(",") if t.strip()]
    except ValueError as exc:
        raise ValueError(f"--uas-ids must be comma-separated integers, got {text!r}") from exc
    if not ids or len(set(ids)) != len(ids) or min(ids) <= 0:
        raise ValueError(f"--uas-ids must be distinct positive ids, got {text!r}")
    return ids


def _uas_nodes(ids: list[int] | None):
    """Every node of the process: one UAS' three, or the host node and three per UAS.

    ``ids`` None: one UAS, namespace and uas_id from the command line.
    """
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.time_source import TimeSource

    from l2f_core.ros.parameters import ParameterBinding
    from l2f_deconflict.nodes.ca_mpc_node import CaMpcNode
    from l2f_deconflict.nodes.lookahead_hub import LookAheadHub
    from l2f_deconflict.nodes.trajectory_broadcast_node import TrajectoryBroadcastNode
    from l2f_planner.nodes.planner_node import PlannerNode
    from l2f_sim.nodes.uas_host_parameters import UAS_HOST_PARAMETERS

    if ids is None:
        return [PlannerNode(), TrajectoryBroadcastNode(), CaMpcNode()]
    host = Node(f"uas_host_{ids[0]}", namespace="/l2f_hosts")
    values = ParameterBinding(host, UAS_HOST_PARAMETERS).values
    topic = values["lookahead_topic"]
    lean = values["lean_uas_nodes"]
    hub = LookAheadHub(host, topic)
    sim_time = bool(host.get_parameter("use_sim_time").value)
    clock = TimeSource(node=host) if sim_time else None
    nodes = [host]
    for uas in ids:
        common = dict(
            namespace=f"/uas_{uas}",
            parameter_overrides=[Parameter("uas_id", value=uas)],
            start_parameter_services=not lean,
            qos_events=not lean,
        )
        uas_nodes = [
            PlannerNode(**common),
            TrajectoryBroadcastNode(lookahead_hub=hub, **common),
            CaMpcNode(lookahead_hub=hub, **common),
        ]
        if clock is not None:
            # Built on sim time (a constructor may read the clock: the planner's t0); now
            # the node's own /clock subscription goes, and the host's time source drives
            # its clock (timers included) from then on.
            for node in uas_nodes:
                node.set_parameters([Parameter("use_sim_time", value=False)])
                clock.attach_clock(node.get_clock())
        nodes += uas_nodes
    return nodes


def main(args=None) -> None:
    """Build the UAS' nodes and spin them until shutdown."""
    from rclpy.utilities import remove_ros_args

    from l2f_core.ros.executors import spin_nodes
    from l2f_core.ros.node_main import exit_if_stuck

    argv = sys.argv if args is None else args
    parser = argparse.ArgumentParser(prog="uas_host", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--uas-ids", default="", help="host these UAS (comma-separated; default: one UAS)"
    )
    opts = parser.parse_args(remove_ros_args(argv)[1:])
    try:
        ids = parse_uas_ids(opts.uas_ids) if opts.uas_ids else None
    except ValueError as exc:
        parser.error(str(exc))

    rclpy.init(args=argv)
    nodes = []
    try:
        nodes = _uas_nodes(ids)
        # One single-threaded executor: the CA-MPCs' service clients are spun by threads
        # of their own.
        spin_nodes(nodes)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        with exit_if_stuck():
            for node in reversed(nodes):
                node.destroy_node()
            rclpy.try_shutdown()


if __name__ == "__main__":
    main()
