"""ros2 launch l2f_sim fleet.launch.py scenario:=case_study_4uas [out:=DIR] [deconfliction:=false]

or, from a plan file: ``plan_file:=PLAN.npz uas_ids:=1,2,3,4 policy:=greedy``.

With ``scenario:=`` (a shipped name or a path, the file ``./l2f sim`` reads) the scenario
is planned into ``out`` (default: a new ``l2f-launch-*`` folder under the temporary
directory), and the simulator, every per-vehicle node, the conflict-resolution service
and the bag recorder (``out/bag``, MCAP) are launched with exactly the node list and
parameters of ``./l2f sim`` (:func:`l2f_sim.sim_cli.run_node_specs`); ``deconfliction``
defaults to the scenario's setting, ``policy`` overrides it.

Native installs only (launch is not on PyPI): the node list comes from
:func:`l2f_sim.fleet.fleet_node_specs`, the same one ``./l2f`` starts as processes.
Closed loop in simulation: ``sim_params:=DIR/params/simulator.yaml`` (written by
``./l2f sim``) adds the simulator node, and every node then runs on its ``/clock``;
``deconfliction:=true`` adds the CA-MPC nodes, otherwise plan followers fly the plans.

``rviz:=true`` also starts RViz 2 on the run's configuration (:mod:`l2f_sim.rviz_config`:
every UAS' planned and flown paths and the markers); a scenario launch writes it as
``out/l2f.rviz`` either way.
"""

import tempfile
from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from l2f_sim.fleet import FleetConfig, fleet_node_specs, simulator_node_spec


def _flag(context, name: str) -> bool:
    return LaunchConfiguration(name).perform(context).lower() in ("1", "true", "yes")


def _launch_node(s) -> Node:
    return Node(
        package=s.package,
        executable=s.executable,
        namespace=s.namespace or None,
        parameters=[p for p in (s.params_file, s.parameters) if p],
        arguments=list(s.arguments),
        output="screen",
    )


def _rviz_nodes(context, path: Path, uas_ids) -> list:
    """The run's RViz configuration written to ``path``; RViz 2 on it with ``rviz:=true``."""
    from l2f_sim.rviz_config import write_rviz_config

    write_rviz_config(path, uas_ids)
    if not _flag(context, "rviz"):
        return []
    return [Node(package="rviz2", executable="rviz2", arguments=["-d", str(path)])]


def _scenario_nodes(context, scenario: str):
    from l2f_sim.launcher import NodeSpec
    from l2f_sim.scenario import Deconfliction, load_scenario
    from l2f_sim.sim_cli import plan_scenario, run_duration, run_info_of, run_node_specs

    sc = load_scenario(scenario)
    out_arg = LaunchConfiguration("out").perform(context)
    out = Path(out_arg) if out_arg else Path(tempfile.mkdtemp(prefix="l2f-launch-"))
    out.mkdir(parents=True, exist_ok=True)
    flag = LaunchConfiguration("deconfliction").perform(context).lower()
    deconflict = (
        sc.deconfliction.enabled if flag in ("", "scenario") else _flag(context, "deconfliction")
    )
    policy = LaunchConfiguration("policy").perform(context) or sc.deconfliction.policy
    plan = plan_scenario(sc, out)
    duration = run_duration(sc, plan)
    ca_mpc = (sc.deconfliction if deconflict else Deconfliction()).ca_mpc_parameters()
    run_info = run_info_of(sc, out, deconflict, policy)
    specs = run_node_specs(
        sc, out, duration, sc.timing.real_time_factor, deconflict, policy, ca_mpc, run_info
    )
    specs.append(
        NodeSpec(
            "l2f_sim", "bag_recorder", "", {"bag_path": str(out / "bag"), "use_sim_time": True}
        )
    )
    return [_launch_node(s) for s in specs] + _rviz_nodes(context, out / "l2f.rviz", sc.uas_ids)


def _nodes(context):
    scenario = LaunchConfiguration("scenario").perform(context)
    if scenario:
        return _scenario_nodes(context, scenario)
    plan_file = LaunchConfiguration("plan_file").perform(context)
    ids = [int(i) for i in LaunchConfiguration("uas_ids").perform(context).split(",") if i]
    sim_params = LaunchConfiguration("sim_params").perform(context)
    config = FleetConfig(
        policy=LaunchConfiguration("policy").perform(context) or "greedy",
        delta=float(LaunchConfiguration("delta").perform(context)),
        start_delay_s=float(LaunchConfiguration("start_delay_s").perform(context)),
        deconfliction=_flag(context, "deconfliction"),
        follow_plans=bool(sim_params) or _flag(context, "follow_plans"),
        use_sim_time=bool(sim_params),
    )
    specs = fleet_node_specs(plan_file, ids, config)
    if sim_params:
        specs.insert(0, simulator_node_spec(sim_params))
    viz = []
    if _flag(context, "rviz"):
        viz = _rviz_nodes(context, Path(tempfile.mkdtemp(prefix="l2f-launch-")) / "l2f.rviz", ids)
    return [_launch_node(s) for s in specs] + viz


def generate_launch_description():
    """Arguments and the fleet's nodes."""
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "scenario", default_value="", description="scenario name or file (./l2f sim)"
            ),
            DeclareLaunchArgument(
                "out", default_value="", description="run folder of a scenario launch"
            ),
            DeclareLaunchArgument(
                "plan_file", default_value="", description="plan .npz (./l2f plan)"
            ),
            DeclareLaunchArgument("uas_ids", default_value="1,2", description="comma-separated"),
            DeclareLaunchArgument(
                "policy", default_value="", description="default: the scenario's, or greedy"
            ),
            DeclareLaunchArgument("delta", default_value="0.1"),
            DeclareLaunchArgument("start_delay_s", default_value="3.0"),
            DeclareLaunchArgument(
                "deconfliction",
                default_value="scenario",
                description="add a ca_mpc_node per UAS (when installed); scenario: its setting",
            ),
            DeclareLaunchArgument(
                "follow_plans",
                default_value="false",
                description="add a plan_follower_node per UAS without CA-MPC",
            ),
            DeclareLaunchArgument(
                "rviz", default_value="false", description="also start RViz 2 on the run"
            ),
            DeclareLaunchArgument(
                "sim_params",
                default_value="",
                description="simulator parameter file: adds the simulator",
            ),
            OpaqueFunction(function=_nodes),
        ]
    )
