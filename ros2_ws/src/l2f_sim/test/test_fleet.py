"""Fleet node lists: today's specs unchanged, CA-MPC only when installed, plan followers."""

import pytest
import yaml

from l2f_sim import fleet
from l2f_sim.fleet import FleetConfig, fleet_node_specs, simulator_node_spec


def _names(specs):
    return [(s.namespace, s.executable) for s in specs]


def test_default_specs_are_the_service_planners_and_broadcasters():
    specs = fleet_node_specs("p.npz", [1, 2])
    assert _names(specs) == [
        ("/l2f", "conflict_resolution_server"),
        ("/uas_1", "planner_node"),
        ("/uas_1", "trajectory_broadcast_node"),
        ("/uas_2", "planner_node"),
        ("/uas_2", "trajectory_broadcast_node"),
    ]
    assert all("use_sim_time" not in s.parameters for s in specs)
    # Only the service may die without stopping the run (the CA-MPC nodes fall back).
    assert [s.required for s in specs] == [False, True, True, True, True]
    assert specs[1].parameters == {"uas_id": 1, "plan_file": "p.npz", "start_delay_s": 3.0}


@pytest.mark.parametrize("installed", [True, False])
def test_deconfliction_adds_ca_mpc_only_when_installed(monkeypatch, installed):
    # Stand-in for the ament index lookup only: the node lists are the real function's.
    real = fleet.executable_installed
    monkeypatch.setattr(
        fleet,
        "executable_installed",
        lambda pkg, exe: installed if (pkg, exe) == fleet.CA_MPC else real(pkg, exe),
    )
    config = FleetConfig(
        deconfliction=True,
        follow_plans=True,
        use_sim_time=True,
        delta=0.2,
        policy="milp",
        ca_mpc_parameters={"separation_margin": 0.04, "segment_separation": True},
    )
    specs = fleet_node_specs("p.npz", [3, 7], config)
    per_uas = [e for ns, e in _names(specs) if ns == "/uas_7"]
    expected = "ca_mpc_node" if installed else "plan_follower_node"
    assert per_uas == ["planner_node", "trajectory_broadcast_node", expected]
    assert all(s.parameters.get("use_sim_time") is True for s in specs)
    last = specs[-1]
    if installed:
        assert last.parameters == {
            "uas_id": 7,
            "delta": 0.2,
            "policy": "milp",
            "fleet_size": 2,
            "separation_margin": 0.04,
            "segment_separation": True,
            "use_sim_time": True,
        }
    else:
        assert last.parameters == {"uas_id": 7, "use_sim_time": True}


def test_no_conflict_detection_and_the_simulator_spec(tmp_path):
    specs = fleet_node_specs(
        "p.npz", [1], FleetConfig(conflict_detection=False, follow_plans=True)
    )
    assert _names(specs) == [("/uas_1", "planner_node"), ("/uas_1", "plan_follower_node")]
    sim = simulator_node_spec(str(tmp_path / "sim.yaml"), {"real_time_factor": 0.0})
    argv = sim.command()
    assert argv[0].endswith("lib/l2f_sim/simulator_node")
    assert argv[1:] == [
        "--ros-args",
        "--params-file",
        str(tmp_path / "sim.yaml"),
        "-p",
        "real_time_factor:=0.0",
    ]
    with pytest.raises(ValueError, match="uas_ids must be distinct positive ids"):
        fleet_node_specs("p.npz", [1, 1])


def test_compose_runs_each_uas_in_one_host_process(monkeypatch):
    monkeypatch.setattr(fleet, "executable_installed", lambda pkg, exe: True)
    config = FleetConfig(
        deconfliction=True,
        follow_plans=True,
        use_sim_time=True,
        compose_uas=True,
        ca_mpc_parameters={"segment_separation": True},
    )
    specs = fleet_node_specs("p.npz", [1, 2], config)
    assert _names(specs) == [
        ("/l2f", "conflict_resolution_server"),
        ("/uas_1", "uas_host"),
        ("/uas_2", "uas_host"),
    ]
    # The host gets what its three nodes would get one by one.
    assert specs[2].parameters == {
        "uas_id": 2,
        "plan_file": "p.npz",
        "start_delay_s": 3.0,
        "delta": 0.1,
        "horizon_steps": 40,
        "policy": "greedy",
        "fleet_size": 2,
        "segment_separation": True,
        "use_sim_time": True,
    }


def test_a_vehicle_s_own_parameters_reach_its_nodes_only(monkeypatch, tmp_path):
    monkeypatch.setattr(fleet, "executable_installed", lambda pkg, exe: True)
    own = {2: {"comm_range": 0.3, "high_acts_after_s": 0.0}}
    base = dict(deconfliction=True, ca_mpc_parameters={"high_acts_after_s": 0.5})
    # One process a node: UAS 2's CA-MPC gets both, its broadcast node the range only.
    specs = fleet_node_specs("p.npz", [1, 2], FleetConfig(**base, vehicle_parameters=own))
    by = {(s.namespace, s.executable): s.parameters for s in specs}
    assert by[("/uas_2", "ca_mpc_node")]["comm_range"] == 0.3
    assert by[("/uas_2", "ca_mpc_node")]["high_acts_after_s"] == 0.0
    assert by[("/uas_2", "trajectory_broadcast_node")]["comm_range"] == 0.3
    assert "high_acts_after_s" not in by[("/uas_2", "trajectory_broadcast_node")]
    assert by[("/uas_1", "ca_mpc_node")]["high_acts_after_s"] == 0.5
    assert "comm_range" not in by[("/uas_1", "ca_mpc_node")]
    # Three UAS a host: those keys leave the shared -p for a file naming every node.
    config = FleetConfig(**base, compose_uas=True, uas_per_host=3, vehicle_parameters=own)
    host = fleet_node_specs("p.npz", [1, 2, 3, 4], config, tmp_path)[1]
    assert host.arguments == ("--uas-ids", "1,2,3")
    assert "high_acts_after_s" not in host.parameters and "comm_range" not in host.parameters
    assert host.command()[host.command().index("--params-file") + 1] == host.params_file
    doc = yaml.safe_load(open(host.params_file))
    assert doc["/uas_2/ca_mpc"]["ros__parameters"] == {"comm_range": 0.3, "high_acts_after_s": 0.0}
    assert doc["/uas_1/ca_mpc"]["ros__parameters"] == {"high_acts_after_s": 0.5}  # the fleet's
    assert doc["/uas_2/trajectory_broadcast"]["ros__parameters"] == {"comm_range": 0.3}
    assert "/uas_1/trajectory_broadcast" not in doc and "/uas_4/ca_mpc" not in doc
    # The last host has no vehicle of its own: no file, the fleet's value on -p.
    last = fleet_node_specs("p.npz", [1, 2, 3, 4], config, tmp_path)[2]
    assert not last.params_file and last.parameters["high_acts_after_s"] == 0.5
    with pytest.raises(ValueError, match="need a params_dir"):
        fleet_node_specs("p.npz", [1, 2, 3, 4], config)
    with pytest.raises(ValueError, match="vehicle_parameters: uas 9 is not in the fleet"):
        fleet_node_specs("p.npz", [1, 2], FleetConfig(vehicle_parameters={9: {"x": 1}}))


def test_several_uas_per_host_share_one_process_per_chunk(monkeypatch):
    monkeypatch.setattr(fleet, "executable_installed", lambda pkg, exe: True)
    config = FleetConfig(deconfliction=True, use_sim_time=True, compose_uas=True, uas_per_host=2)
    specs = fleet_node_specs("p.npz", [1, 2, 3, 4, 5], config)
    hosts = specs[1:]
    assert [(s.namespace, s.executable) for s in hosts] == [("", "uas_host")] * 3
    # Ids in order, two per process, the last one alone; no per-UAS id or namespace.
    assert [s.arguments for s in hosts] == [
        ("--uas-ids", "1,2"),
        ("--uas-ids", "3,4"),
        ("--uas-ids", "5"),
    ]
    assert [s.label for s in hosts] == ["uas_host_1", "uas_host_3", "uas_host_5"]
    assert "uas_id" not in hosts[0].parameters
    assert hosts[0].parameters["plan_file"] == "p.npz" and hosts[0].parameters["use_sim_time"]
    assert hosts[0].parameters["lean_uas_nodes"] is True
    argv = hosts[1].command()
    assert argv[1:4] == ["--uas-ids", "3,4", "--ros-args"] and "__ns:=" not in " ".join(argv)
    with pytest.raises(ValueError, match="uas_per_host"):
        FleetConfig(uas_per_host=0)


def test_a_common_start_time_reaches_every_planner_and_is_validated():
    specs = fleet_node_specs("p.npz", [1, 2], FleetConfig(start_time_s=1234.5))
    planners = [s for s in specs if s.executable == "planner_node"]
    assert [s.parameters["start_time_s"] for s in planners] == [1234.5, 1234.5]
    with pytest.raises(ValueError, match="start_time_s"):
        FleetConfig(start_time_s=-1.0)
    with pytest.raises(ValueError, match="start_time_s"):
        FleetConfig(start_time_s=float("nan"))
