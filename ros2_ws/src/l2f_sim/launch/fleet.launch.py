"""ros2 launch l2f_sim fleet.launch.py plan_file:=PLAN.npz uas_ids:=1,2,3,4 policy:=greedy.

Native installs only (launch is not on PyPI): the node list comes from
:func:`l2f_sim.fleet.fleet_node_specs`, the same one ``./l2f`` starts as processes.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from l2f_sim.fleet import FleetConfig, fleet_node_specs


def _nodes(context):
    plan_file = LaunchConfiguration("plan_file").perform(context)
    ids = [int(i) for i in LaunchConfiguration("uas_ids").perform(context).split(",") if i]
    config = FleetConfig(policy=LaunchConfiguration("policy").perform(context),
                         delta=float(LaunchConfiguration("delta").perform(context)))
    return [
        Node(package=s.package, executable=s.executable, namespace=s.namespace,
             parameters=[s.parameters], output="screen")
        for s in fleet_node_specs(plan_file, ids, config)
    ]


def generate_launch_description():
    """Arguments and the fleet's nodes."""
    return LaunchDescription([
        DeclareLaunchArgument("plan_file", description="plan .npz (./l2f plan)"),
        DeclareLaunchArgument("uas_ids", default_value="1,2", description="comma-separated"),
        DeclareLaunchArgument("policy", default_value="greedy"),
        DeclareLaunchArgument("delta", default_value="0.1"),
        OpaqueFunction(function=_nodes),
    ])
