"""One process per UAS: its planner, trajectory-broadcast and CA-MPC nodes in one executor.

The same node classes as the three executables ``planner_node``,
``trajectory_broadcast_node`` and ``ca_mpc_node`` (what ``ros2 run`` starts one by one),
composed the way a ROS 2 component container composes C++ nodes: one process, one DDS
participant, one executor (:mod:`l2f_deconflict.nodes.executors`), so a UAS costs one
Python interpreter waking on ``/clock`` instead of three. The command line is shared:
``--ros-args -r __ns:=/uas_<id> -p ...`` gives every node the namespace and the
parameters it declares (``uas_id``, ``delta`` and ``horizon_steps`` mean the same to all
three).

``ros2 run l2f_sim uas_host --ros-args -r __ns:=/uas_1 -p uas_id:=1 -p plan_file:=plan.npz``
"""

from __future__ import annotations

import rclpy
from rclpy.executors import ExternalShutdownException


def main(args=None) -> None:
    """Build the UAS' three nodes and spin them until shutdown."""
    from l2f_deconflict.nodes.ca_mpc_node import CaMpcNode
    from l2f_deconflict.nodes.executors import spin_nodes
    from l2f_deconflict.nodes.trajectory_broadcast_node import TrajectoryBroadcastNode
    from l2f_planner.nodes.planner_node import PlannerNode

    rclpy.init(args=args)
    nodes = []
    try:
        nodes = [PlannerNode(), TrajectoryBroadcastNode(), CaMpcNode()]
        # One single-threaded executor: the CA-MPC's service client is spun by a thread of
        # its own.
        spin_nodes(nodes)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
