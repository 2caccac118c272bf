"""fleet.launch.py ``scenario:=``: the node list and parameters of ``./l2f sim``.

``launch`` and ``launch_ros`` are not on PyPI, so where they are missing the launch file runs
against minimal stand-ins that only record what it asks for (``LaunchConfiguration`` reads
the arguments given here, ``Node`` keeps its keyword arguments); on a native install the real
modules are used and the test is the same.
"""

from __future__ import annotations

import importlib.util
import sys
import types
from pathlib import Path

import yaml

LAUNCH_FILE = Path(__file__).resolve().parents[1] / "launch" / "fleet.launch.py"


def _stand_ins(monkeypatch) -> None:
    try:
        import launch  # noqa: F401
        import launch_ros  # noqa: F401

        return
    except ImportError:
        pass

    class LaunchConfiguration:
        def __init__(self, name):
            self.name = name

        def perform(self, context):
            return context[self.name]

    class Recorded:
        def __init__(self, *args, **kwargs):
            self.args, self.kwargs = args, kwargs

    modules = {
        "launch": {"LaunchDescription": Recorded},
        "launch.actions": {"DeclareLaunchArgument": Recorded, "OpaqueFunction": Recorded},
        "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration},
        "launch_ros": {},
        "launch_ros.actions": {"Node": Recorded},
    }
    for name, attrs in modules.items():
        mod = types.ModuleType(name)
        for k, v in attrs.items():
            setattr(mod, k, v)
        monkeypatch.setitem(sys.modules, name, mod)


def _load(monkeypatch):
    _stand_ins(monkeypatch)
    spec = importlib.util.spec_from_file_location("fleet_launch", LAUNCH_FILE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _scenario_context(scenario: str, out, **more) -> dict:
    """The launch arguments of ``scenario:=SCENARIO out:=OUT`` (``more`` over the defaults)."""
    base = {"deconfliction": "scenario", "policy": "", "plan_file": "", "rviz": "false"}
    return {"scenario": scenario, "out": str(out), **base, **more}


def test_scenario_launch_plans_and_starts_what_l2f_sim_starts(monkeypatch, tmp_path):
    mod = _load(monkeypatch)
    context = _scenario_context("headon_2uas", tmp_path)
    nodes = mod._nodes(context)
    got = [(n.kwargs["package"], n.kwargs["executable"], n.kwargs["namespace"]) for n in nodes]
    assert got == [
        ("l2f_sim", "simulator_node", None),
        ("l2f_deconflict", "conflict_resolution_server", "/l2f"),
        ("l2f_planner", "planner_node", "/uas_1"),
        ("l2f_deconflict", "trajectory_broadcast_node", "/uas_1"),
        ("l2f_deconflict", "ca_mpc_node", "/uas_1"),
        ("l2f_planner", "planner_node", "/uas_2"),
        ("l2f_deconflict", "trajectory_broadcast_node", "/uas_2"),
        ("l2f_deconflict", "ca_mpc_node", "/uas_2"),
        ("l2f_sim", "viz_node", None),
        ("l2f_sim", "bag_recorder", None),
    ]
    assert (tmp_path / "plan.npz").is_file()
    sim_params = yaml.safe_load((tmp_path / "params" / "simulator.yaml").read_text())
    assert sim_params["/**"]["ros__parameters"]["vehicle_ids"] == [1, 2]
    ca_mpc = nodes[4].kwargs["parameters"][-1]
    assert ca_mpc["segment_separation"] is True and ca_mpc["separation_margin"] > 0
    assert nodes[-1].kwargs["parameters"][-1]["bag_path"] == str(tmp_path / "bag")
    # deconfliction:=false flies the plans with plan followers.
    context.update(deconfliction="false", out=str(tmp_path / "off"))
    off = [n.kwargs["executable"] for n in mod._nodes(context)]
    assert "ca_mpc_node" not in off and off.count("plan_follower_node") == 2


def test_rviz_true_adds_rviz_on_the_run_s_configuration(monkeypatch, tmp_path):
    mod = _load(monkeypatch)
    context = _scenario_context("crossing_2uas", tmp_path, rviz="true")
    rviz = mod._nodes(context)[-1]
    assert (rviz.kwargs["package"], rviz.kwargs["executable"]) == ("rviz2", "rviz2")
    assert rviz.kwargs["arguments"] == ["-d", str(tmp_path / "l2f.rviz")]
    doc = yaml.safe_load((tmp_path / "l2f.rviz").read_text())
    topics = [
        d["Topic"]["Value"] for d in doc["Visualization Manager"]["Displays"] if "Topic" in d
    ]
    assert "/uas_2/path/flown" in topics
    # From a plan file too: the configuration of the UAS given.
    context.update(scenario="", plan_file="p.npz", uas_ids="3,4", delta="0.1")
    context.update(start_delay_s="3.0", follow_plans="false", sim_params="", deconfliction="0")
    rviz = mod._nodes(context)[-1]
    doc = yaml.safe_load(open(rviz.kwargs["arguments"][1]).read())
    topics = [
        d["Topic"]["Value"] for d in doc["Visualization Manager"]["Displays"] if "Topic" in d
    ]
    assert "/uas_4/path/planned" in topics and "/uas_1/path/planned" not in topics


def test_a_vehicle_s_own_settings_reach_its_launched_nodes(monkeypatch, tmp_path):
    mod = _load(monkeypatch)
    # headon_short_range: UAS 1 checks peers within 0.5 m only
    context = _scenario_context("headon_short_range", tmp_path)
    params = {
        (n.kwargs["namespace"], n.kwargs["executable"]): n.kwargs["parameters"][-1]
        for n in mod._nodes(context)
    }
    for executable in ("ca_mpc_node", "trajectory_broadcast_node"):
        assert params[("/uas_1", executable)]["comm_range"] == 0.5
        assert "comm_range" not in params[("/uas_2", executable)]
    assert params[("/uas_2", "ca_mpc_node")]["high_acts_after_s"] == 0.5
