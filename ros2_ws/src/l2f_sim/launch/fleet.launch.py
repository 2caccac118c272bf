"""ros2 launch l2f_sim fleet.launch.py plan_file:=PLAN.npz uas_ids:=1,2,3,4 policy:=greedy.

Native installs only (launch is not on PyPI): the node list comes from
:func:`l2f_sim.fleet.fleet_node_specs`, the same one ``./l2f`` starts as processes.
Closed loop in simulation: ``sim_params:=DIR/params/simulator.yaml`` (written by
``./l2f sim``) adds the simulator node, and every node then runs on its ``/clock``;
``deconfliction:=true`` adds the CA-MPC nodes, otherwise plan followers fly the plans.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from l2f_sim.fleet import FleetConfig, fleet_node_specs, simulator_node_spec


def _flag(context, name: str) -> bool:
    return LaunchConfiguration(name).perform(context).lower() in ("1", "true", "yes")


def _nodes(context):
    plan_file = LaunchConfiguration("plan_file").perform(context)
    ids = [int(i) for i in LaunchConfiguration("uas_ids").perform(context).split(",") if i]
    sim_params = LaunchConfiguration("sim_params").perform(context)
    config = FleetConfig(
        policy=LaunchConfiguration("policy").perform(context),
        delta=float(LaunchConfiguration("delta").perform(context)),
        start_delay_s=float(LaunchConfiguration("start_delay_s").perform(context)),
        deconfliction=_flag(context, "deconfliction"),
        follow_plans=bool(sim_params) or _flag(context, "follow_plans"),
        use_sim_time=bool(sim_params),
    )
    specs = fleet_node_specs(plan_file, ids, config)
    if sim_params:
        specs.insert(0, simulator_node_spec(sim_params))
    return [
        Node(
            package=s.package,
            executable=s.executable,
            namespace=s.namespace or None,
            parameters=[p for p in (s.params_file, s.parameters) if p],
            output="screen",
        )
        for s in specs
    ]


def generate_launch_description():
    """Arguments and the fleet's nodes."""
    return LaunchDescription(
        [
            DeclareLaunchArgument("plan_file", description="plan .npz (./l2f plan)"),
            DeclareLaunchArgument("uas_ids", default_value="1,2", description="comma-separated"),
            DeclareLaunchArgument("policy", default_value="greedy"),
            DeclareLaunchArgument("delta", default_value="0.1"),
            DeclareLaunchArgument("start_delay_s", default_value="3.0"),
            DeclareLaunchArgument(
                "deconfliction",
                default_value="false",
                description="add a ca_mpc_node per UAS (when installed)",
            ),
            DeclareLaunchArgument(
                "follow_plans",
                default_value="false",
                description="add a plan_follower_node per UAS without CA-MPC",
            ),
            DeclareLaunchArgument(
                "sim_params",
                default_value="",
                description="simulator parameter file: adds the simulator",
            ),
            OpaqueFunction(function=_nodes),
        ]
    )
