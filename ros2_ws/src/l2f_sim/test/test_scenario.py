"""Scenario files: the shipped ones, parameters, and validation errors naming the entry."""

import math

import numpy as np
import pytest
import yaml

from l2f_sim.scenario import (
    check_spawn,
    load_scenario,
    parse_override,
    parse_scenario,
    shipped_scenarios,
)
from l2f_sim.world import FleetWorld

MISSIONS = "headon_2uas"


def _doc(**extra) -> dict:
    doc = {"name": "t", "mission": MISSIONS, "deconfliction": {"enabled": False}}
    doc.update(extra)
    return doc


def test_shipped_scenarios_load_with_their_missions():
    names = set(shipped_scenarios())
    assert {"headon_2uas", "crossing_2uas", "case_study_4uas", "circle_swap"} <= names
    head = load_scenario("headon_2uas")
    assert head.uas_ids == [1, 2] and head.delta == 0.1
    # Spawn states are the mission's initial states.
    np.testing.assert_allclose(head.initial_positions, [[-1.5, 0.0, 1.0], [1.5, 0.0, 1.0]])
    case = load_scenario("case_study_4uas")
    assert case.uas_ids == [1, 2, 3, 4]
    assert case.mission().n_steps == 40


def test_deconfliction_settings_reach_the_ca_mpc_nodes():
    sc = load_scenario("headon_2uas")
    params = sc.deconfliction.ca_mpc_parameters()
    # The shipped scenarios fly with tracking margins, smooth inputs and segment checks.
    assert params["separation_margin"] > 0 and params["tube_margin"] > 0
    assert params["smooth_inputs"] and params["segment_separation"]
    paper = parse_scenario(_doc(deconfliction={"enabled": True})).deconfliction
    assert paper.ca_mpc_parameters() == {
        "separation_margin": 0.0,
        "tube_margin": 0.0,
        "smooth_inputs": False,
        "input_rate_weight": 0.0,
        "segment_separation": False,
        "avoid_others": 0,
        "candidate_search": 0,
        "terminal_margin": 0.0,
        "candidate_scoring": "flown",
    }
    # A further UAS' slack weight goes to the nodes only when the scenario sets one.
    weighted = parse_scenario(_doc(deconfliction={"others_weight_high": 0.5})).deconfliction
    assert weighted.ca_mpc_parameters()["others_weight_high"] == 0.5
    assert "others_weight_low" not in weighted.ca_mpc_parameters()
    assert "others_rule" not in weighted.ca_mpc_parameters()
    ruled = parse_scenario(_doc(deconfliction={"others_rule": "nearest"})).deconfliction
    assert ruled.ca_mpc_parameters()["others_rule"] == "nearest"


def test_circle_swap_scales_from_the_command_line():
    sc = load_scenario("circle_swap", dict([parse_override("n=8")]))
    assert sc.uas_ids == list(range(1, 9)) and sc.parameters["n"] == 8
    r = np.hypot(sc.initial_positions[:, 0], sc.initial_positions[:, 1])
    np.testing.assert_allclose(r, 1.5)
    angles = np.unwrap(np.arctan2(sc.initial_positions[:, 1], sc.initial_positions[:, 0]))
    np.testing.assert_allclose(np.diff(angles), 2 * math.pi / 8)
    mission = sc.mission()
    # Each goal is the antipode of the start.
    goals = {r.name: r.box.centre for r in mission.regions}
    np.testing.assert_allclose(goals["goal_3"][:2], -sc.initial_positions[2, :2], atol=1e-12)
    with pytest.raises(ValueError, match=r"--set m: unknown parameter .*'n'"):
        load_scenario("circle_swap", {"m": 3})
    with pytest.raises(ValueError, match=r"generator.n: must be an integer >= 1"):
        load_scenario("circle_swap", {"n": 0})


@pytest.mark.parametrize(
    ("doc", "match"),
    [
        (_doc(colour="red"), r"scenario: unknown key 'colour'"),
        (
            _doc(deconfliction={"enabled": True, "polcy": "x"}),
            r"deconfliction: unknown key 'polcy'",
        ),
        (_doc(deconfliction={"policy": "best"}), r"deconfliction.policy: unknown policy 'best'"),
        (
            _doc(deconfliction={"separation_margin": -0.01}),
            r"deconfliction.separation_margin: must be >= 0",
        ),
        (_doc(deconfliction={"tube_margin": "big"}), r"deconfliction.tube_margin"),
        (
            _doc(deconfliction={"terminal_margin": -0.05}),
            r"deconfliction.terminal_margin: must be >= 0",
        ),
        (
            _doc(deconfliction={"segment_separation": "yes"}),
            r"deconfliction.segment_separation: must be true or false",
        ),
        (
            _doc(mission="no_such_mission.yaml"),
            r"mission: mission file 'no_such_mission.yaml' "
            r"not found",
        ),
        (_doc(delta=float("nan")), r"delta: must be finite"),
        (_doc(delta=-0.1), r"delta: must be > 0"),
        (
            _doc(
                vehicles=[{"id": 1, "initial": {"position": [0.0, float("nan"), 1.0]}}, {"id": 2}]
            ),
            r"vehicles\[0\].initial.position\[1\]: must be finite",
        ),
        (
            _doc(
                vehicles=[
                    {"id": 1, "initial": {"position": [0.0, 0.0, 1.0]}},
                    {"id": 2, "initial": {"position": [0.05, 0.02, 1.01]}},
                ]
            ),
            r"vehicles\[1\].initial.position: uas 2 .* spawns inside vehicles\[0\] \(uas 1",
        ),
        (_doc(vehicles=[{"id": 1}, {"id": 3}]), r"vehicles\[1\].id: id 3 is not in the mission"),
        (_doc(vehicles=[{"id": 1}]), r"vehicles: the mission's vehicle\(s\) \[2\] are missing"),
        (
            _doc(vehicles=[{"id": 1, "initial": {"heading": 1}}, {"id": 2}]),
            r"vehicles\[0\].initial: unknown key 'heading'",
        ),
        (_doc(sim={"odom_rate_hz": 7}), r"sim.odom_rate_hz: 7 must divide physics_hz 240"),
        (
            _doc(sim={"clock_rate_hz": 15}),
            r"sim.clock_rate_hz: must be >= 10 and divide odom_rate_hz 40, got 15",
        ),
        (_doc(sim={"clock_rate_hz": 5}), r"sim.clock_rate_hz: must be >= 10 .*, got 5"),
        (
            _doc(deconfliction={"candidate_scoring": "best"}),
            r"deconfliction.candidate_scoring: must be lp or flown, got 'best'",
        ),
        (
            _doc(deconfliction={"others_weight_low": 0}),
            r"deconfliction.others_weight_low: must be > 0, got 0",
        ),
        (
            _doc(deconfliction={"adopt_when_clear": "yes"}),
            r"deconfliction.adopt_when_clear: must be true or false, got 'yes'",
        ),
        (
            _doc(deconfliction={"search_alone_first": 1}),
            r"deconfliction.search_alone_first: must be true or false, got 1",
        ),
        (
            _doc(deconfliction={"repeat_proposal": "on"}),
            r"deconfliction.repeat_proposal: must be true or false, got 'on'",
        ),
        (
            _doc(deconfliction={"high_acts_after_s": -0.5}),
            r"deconfliction.high_acts_after_s: must be >= 0, got -0.5",
        ),
        (
            _doc(deconfliction={"others_rule": "all"}),
            r"deconfliction.others_rule: must be one of nearest, violated, got 'all'",
        ),
        (
            _doc(deconfliction={"comm_range": 0}),
            r"deconfliction.comm_range: must be > 0, got 0",
        ),
        (
            _doc(vehicles=[{"id": 1, "deconfliction": {"comm_range": -1}}, {"id": 2}]),
            r"vehicles\[0\].deconfliction.comm_range: must be > 0, got -1",
        ),
        (
            _doc(vehicles=[{"id": 1}, {"id": 2, "deconfliction": {"policy": "milp"}}]),
            r"vehicles\[1\].deconfliction: unknown key 'policy'",
        ),
        (
            _doc(vehicles=[{"id": 1, "deconfliction": {"repeat_proposal": 1}}, {"id": 2}]),
            r"vehicles\[0\].deconfliction.repeat_proposal: must be true or false, got 1",
        ),
        (_doc(sim={"setpoint_hold": "spline"}), r"sim.setpoint_hold: unknown hold 'spline'"),
        (
            _doc(sim={"follow_intended": "on"}),
            r"sim.follow_intended: must be true or false, got 'on'",
        ),
        (
            _doc(sim={"track_intended": 1}),
            r"sim.track_intended: must be true or false, got 1",
        ),
        (_doc(sim={"lateral_lead_s": -0.1}), r"sim.lateral_lead_s: must be >= 0, got -0.1"),
        (_doc(sim={"lateral_lead_s": 2}), r"sim.lateral_lead_s: must be <= 1 s, got 2.0"),
        (_doc(timing={"real_time_factor": -1}), r"timing.real_time_factor: must be >= 0"),
        (_doc(plan="x.npz"), r"scenario: needs exactly one of mission, plan, generator"),
        (_doc(mission="${nope}"), r"mission: unknown parameter 'nope'"),
    ],
)
def test_invalid_entries_are_named(doc, match):
    with pytest.raises(ValueError, match=match):
        parse_scenario(doc)


def test_load_scenario_prefixes_the_file_name(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(_doc(delta=".nan")).replace("'.nan'", ".nan"))
    with pytest.raises(ValueError, match=r"^bad.yaml: delta: must be finite"):
        load_scenario(path)
    with pytest.raises(ValueError, match=r"no shipped scenario of that name"):
        load_scenario("nonexistent_scenario")


def _two_uas_plan(**extra) -> dict:
    """A plan file's arrays: UAS 4 and 9 hovering 1 m apart for two steps (``extra`` keys)."""
    return {
        "dt": np.float64(0.1),
        "uas_ids": np.array([4, 9], dtype=np.int64),
        "positions": np.array([[[0, 0, 1.0]] * 3, [[1, 0, 1.0]] * 3]),
        "velocities": np.zeros((2, 3, 3)),
        "rho": np.array([0.1, 0.2]),
        "plan_time_s": np.zeros(2),
        **extra,
    }


def test_plan_file_scenario_spawns_at_the_plan_start(tmp_path):
    np.savez(tmp_path / "p.npz", **_two_uas_plan())
    sc = parse_scenario({"plan": "p.npz"}, base_dir=tmp_path)
    assert sc.uas_ids == [4, 9] and sc.mission() is None
    np.testing.assert_allclose(sc.initial_positions, [[0, 0, 1.0], [1, 0, 1.0]])
    with pytest.raises(ValueError, match=r"vehicles\[1\].initial.position: .* from the plan's"):
        parse_scenario(
            {
                "plan": "p.npz",
                "vehicles": [{"id": 4}, {"id": 9, "initial": {"position": [1.0, 0.5, 1.0]}}],
            },
            base_dir=tmp_path,
        )


def test_a_plan_file_given_as_the_scenario_flies_with_the_shipped_settings(tmp_path):
    plan = _two_uas_plan(delta=np.float64(0.15))  # an extra key the plan file may carry
    np.savez(tmp_path / "my_plan.npz", **plan)
    sc = load_scenario(tmp_path / "my_plan.npz")
    shipped = load_scenario("case_study_4uas").deconfliction
    assert sc.name == "my_plan" and sc.uas_ids == [4, 9] and sc.delta == 0.15
    assert sc.deconfliction == shipped  # the case study's settings, the LSTM deciding
    np.testing.assert_allclose(sc.initial_positions, [[0, 0, 1.0], [1, 0, 1.0]])
    with pytest.raises(ValueError, match=r"plan file '.*none.npz': no such file"):
        load_scenario(tmp_path / "none.npz")
    plan["positions"][1, 2, 0] = np.nan
    np.savez(tmp_path / "nan_plan.npz", **plan)
    with pytest.raises(ValueError, match=r"nan_plan.npz': positions holds a non-finite value"):
        load_scenario(tmp_path / "nan_plan.npz")  # before any node starts
    with pytest.raises(
        ValueError, match=r"plan_file.yaml: plan: must be a file path.*--set plan="
    ):
        load_scenario("plan_file")  # the scenario by name needs --set plan=PATH
    with pytest.raises(ValueError, match=r"--set plan: the plan file is the scenario given"):
        load_scenario(tmp_path / "my_plan.npz", {"plan": "other.npz"})  # not silently ignored
    plan["positions"] = np.array([[[0, 0, 1.0]] * 3, [[0.05, 0, 1.0]] * 3])
    np.savez(tmp_path / "close.npz", **plan)
    # The error names the file the user gave, not the shipped scenario that flies it.
    with pytest.raises(ValueError, match=r"^plan file '.*close.npz': vehicles\[1\].initial"):
        load_scenario(tmp_path / "close.npz")


def test_a_mission_file_given_as_the_scenario_is_planned_with_the_shipped_settings(tmp_path):
    from l2f_sim.scenario import _mission_dirs

    source = _mission_dirs()[0] / "case_study_4uas.yaml"
    sc = load_scenario(source)
    shipped = load_scenario("case_study_4uas")
    assert sc.name == "case_study_4uas" and sc.uas_ids == [1, 2, 3, 4] and sc.delta == 0.1
    assert sc.deconfliction == shipped.deconfliction
    np.testing.assert_allclose(sc.initial_positions, shipped.initial_positions)
    assert sc.mission().n_steps == 40
    doc = yaml.safe_load(source.read_text())
    doc["uas"][1]["mission"]["eventually"]["interval"] = [0, 5]  # beyond its 4 s
    (tmp_path / "late.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(ValueError, match=r"mission file '.*late.yaml': uas\[1\].mission"):
        load_scenario(tmp_path / "late.yaml")
    with pytest.raises(ValueError, match=r"mission_file.yaml: mission: must be a file path"):
        load_scenario("mission_file")  # by name it needs --set mission=PATH


def test_a_planned_run_flies_again_from_its_plan_file_with_its_mission(tmp_path):
    """A run's plan.npz keeps the mission, so flown again alone it is scored on it."""
    from l2f_planner.plan_file import MISSION_KEY, plan_mission, read_plan
    from l2f_planner.robustness import robustness
    from l2f_sim.sim_cli import plan_scenario

    first, again = tmp_path / "first", tmp_path / "again"
    first.mkdir(), again.mkdir()
    plan_scenario(load_scenario("headon_2uas"), first)
    plan = read_plan(first / "plan.npz")
    mission = plan_mission(plan)
    for j, u in enumerate(mission.uas):  # the kept formulas give the plan's rho
        assert robustness(u.formula, plan.positions[j]) == pytest.approx(plan.rho[j])
    summary = plan_scenario(load_scenario(first / "plan.npz"), again)
    assert summary["mission"] == "headon_2uas"
    kept = yaml.safe_load((again / "mission.yaml").read_text())
    assert kept == yaml.safe_load((first / "mission.yaml").read_text()) | {"name": "headon_2uas"}

    with np.load(first / "plan.npz") as data:
        arrays = {k: data[k] for k in data.files}
    doc = yaml.safe_load(str(arrays[MISSION_KEY]))
    doc["uas"][0]["id"] = 5
    np.savez(tmp_path / "other.npz", **(arrays | {MISSION_KEY: np.array(yaml.safe_dump(doc))}))
    with pytest.raises(ValueError, match=r"other.npz': mission_yaml: the mission's vehicles"):
        load_scenario(tmp_path / "other.npz")  # before anything is planned or started


def test_spawn_check_agrees_with_the_world():
    """check_spawn and FleetWorld (independent code) accept and reject the same spawns."""
    from l2f_sim.scenario import VehicleSpec

    rng = np.random.default_rng(3)
    verdicts = []
    for _ in range(24):
        gap = rng.uniform([-0.15, -0.15, -0.04], [0.15, 0.15, 0.04])
        pos = [(0.0, 0.0, 1.0), tuple(np.array([0.0, 0.0, 1.0]) + gap)]
        try:
            check_spawn([VehicleSpec(1, pos[0]), VehicleSpec(2, pos[1])])
            ours = True
        except ValueError:
            ours = False
        try:
            FleetWorld(np.array(pos)).close()
            world = True
        except ValueError:
            world = False
        assert ours == world, pos
        verdicts.append(ours)
    assert any(verdicts) and not all(verdicts)  # both outcomes were exercised


def test_command_line_overrides_reach_the_ca_mpc_parameters():
    from l2f_sim.sim_cli import _ca_mpc_parameters, _parser

    sc = load_scenario("circle_swap")
    args = _parser().parse_args(
        ["circle_swap", "--others-weight-high", "0.5", "--avoid-others", "8"]
        + ["--others-rule", "nearest", "--adopt-when-clear", "off", "--search-alone-first", "on"]
        + ["--decide-onboard", "on"]
    )
    assert sc.deconfliction.ca_mpc_parameters()["adopt_when_clear"] is True  # shipped
    params = _ca_mpc_parameters(sc, args)
    assert params["adopt_when_clear"] is False and params["search_alone_first"] is True
    assert params["decide_onboard"] is True
    assert "search_alone_first" not in sc.deconfliction.ca_mpc_parameters()  # node default
    assert params["others_weight_high"] == 0.5 and params["avoid_others"] == 8
    assert params["others_rule"] == "nearest"
    assert "others_weight_low" not in params  # the node's default
    # The radio-link switches: set in a scenario file, they reach the node; unset, its default.
    radio = parse_scenario(
        _doc(deconfliction={"repeat_proposal": True, "follow_late_proposal": False})
    ).deconfliction.ca_mpc_parameters()
    assert radio["repeat_proposal"] is True and radio["follow_late_proposal"] is False
    assert "high_acts_after_s" not in radio
    bad = _parser().parse_args(["circle_swap", "--others-weight-low", "-1"])
    with pytest.raises(ValueError, match="--others-weight-low must be > 0, got -1.0"):
        _ca_mpc_parameters(sc, bad)


def test_the_method_reaches_the_ca_mpc_nodes_from_the_flag_or_the_scenario():
    from l2f_sim.sim_cli import _ca_mpc_parameters, _parser

    sc = load_scenario("circle_swap")
    assert "method" not in _ca_mpc_parameters(sc, _parser().parse_args(["circle_swap"]))
    flagged = _parser().parse_args(["circle_swap", "--method", "multi"])
    assert _ca_mpc_parameters(sc, flagged)["method"] == "multi"
    with pytest.raises(SystemExit):  # refused by the parser, before anything starts
        _parser().parse_args(["circle_swap", "--method", "orca"])
    doc = parse_scenario(_doc(deconfliction={"method": "multi", "multi_neighbours": 4}))
    params = doc.deconfliction.ca_mpc_parameters()
    assert params["method"] == "multi" and params["multi_neighbours"] == 4
    with pytest.raises(ValueError, match=r"deconfliction.method: must be one of pairwise, multi"):
        parse_scenario(_doc(deconfliction={"method": "orca"}))


def test_a_vehicle_s_own_settings_are_what_it_changes_over_the_fleet():
    doc = _doc(
        deconfliction={"enabled": True, "separation_margin": 0.04, "high_acts_after_s": 0.5},
        vehicles=[
            # Same margin as the fleet's (no change), its own range and switch.
            {"id": 1, "deconfliction": {"separation_margin": 0.04, "comm_range": 0.3}},
            {"id": 2, "deconfliction": {"high_acts_after_s": 0.0, "repeat_proposal": True}},
        ],
    )
    sc = parse_scenario(doc)
    assert sc.deconfliction.ca_mpc_parameters()["high_acts_after_s"] == 0.5
    assert "comm_range" not in sc.deconfliction.ca_mpc_parameters()  # the nodes' default
    assert sc.vehicle_ca_mpc_parameters() == {
        1: {"comm_range": 0.3},
        2: {"high_acts_after_s": 0.0, "repeat_proposal": True},
    }
    assert parse_scenario(_doc()).vehicle_ca_mpc_parameters() == {}
    # The shipped short-range head-on: the low's range from a scenario parameter.
    short = load_scenario("headon_short_range", {"range": 0.4, "after": 0})
    assert short.vehicle_ca_mpc_parameters() == {1: {"comm_range": 0.4}}
    assert short.deconfliction.ca_mpc_parameters()["high_acts_after_s"] == 0.0


def test_a_parameter_file_gives_every_ca_mpc_node_its_settings(tmp_path):
    from pathlib import Path

    from l2f_sim.sim_cli import RUN_OWNED, _ca_mpc_parameters, _parser, read_ca_mpc_parameters

    config = Path(__file__).resolve().parents[2] / "l2f_deconflict" / "config"
    onboard, own = read_ca_mpc_parameters(config / "onboard.yaml")
    assert own == {}
    # The radio-link switches come from the file; what the run sets itself does not.
    assert onboard["repeat_proposal"] is True and onboard["high_acts_after_s"] == 0.5
    assert not set(RUN_OWNED) & set(onboard)
    assert read_ca_mpc_parameters(config / "paper.yaml")[0]["smooth_inputs"] is False
    sc = load_scenario("headon_2uas")
    args = _parser().parse_args(
        ["headon_2uas", "--ca-mpc-params", str(config / "onboard.yaml"), "--avoid-others", "2"]
    )
    params = _ca_mpc_parameters(sc, args)
    assert params["follow_late_proposal"] is True and "fleet_size" not in params
    assert params["avoid_others"] == 2  # the flag over the file (16)
    # A later matching entry overrides an earlier one; other nodes' entries are not read.
    path = tmp_path / "p.yaml"
    path.write_text(
        "/**:\n  ros__parameters: {tube_margin: 0.01, delta: 0.3}\n"
        "/**/ca_mpc:\n  ros__parameters: {tube_margin: 0.03}\n"
        "/**/trajectory_broadcast:\n  ros__parameters: {tube_margin: 9.0}\n"
    )
    assert read_ca_mpc_parameters(path) == ({"tube_margin": 0.03}, {})
    # An entry for one UAS' node: as rcl applies it, in the file's order.
    path.write_text(
        "/uas_2/ca_mpc:\n  ros__parameters: {tube_margin: 0.05, comm_range: 1.0}\n"
        "/**:\n  ros__parameters: {tube_margin: 0.01}\n"
        "uas_1/ca_mpc:\n  ros__parameters: {comm_range: 0.5, fleet_size: 9}\n"
    )
    shared, own = read_ca_mpc_parameters(path)
    # UAS 2's tube margin came before /** and lost to it; fleet_size is the run's.
    assert shared == {"tube_margin": 0.01}
    assert own == {1: {"comm_range": 0.5}, 2: {"comm_range": 1.0}}
    from l2f_sim.sim_cli import _vehicle_ca_mpc_parameters

    short = load_scenario("headon_short_range")  # UAS 1's own comm_range 0.5
    args = _parser().parse_args(["headon_short_range", "--ca-mpc-params", str(path)])
    assert _vehicle_ca_mpc_parameters(short, args) == {
        1: {"comm_range": 0.5},
        2: {"comm_range": 1.0},
    }
    # The paper's CA-MPC keeps the radio: each UAS' comm_range, not UAS 2's tube margin.
    paper = _parser().parse_args(["headon_short_range", "--paper-campc"])
    assert _vehicle_ca_mpc_parameters(short, paper) == {1: {"comm_range": 0.5}}
    paper.ca_mpc_params = path
    assert _vehicle_ca_mpc_parameters(short, paper) == {
        1: {"comm_range": 0.5},
        2: {"comm_range": 1.0},
    }
    fleet = parse_scenario(_doc(deconfliction={"comm_range": 2.0, "tube_margin": 0.05}))
    paper = _parser().parse_args(["x", "--paper-campc"])
    params = _ca_mpc_parameters(fleet, paper)
    assert params["comm_range"] == 2.0 and params["tube_margin"] == 0.0
    # --paper-campc is the paper's over a file's switches too; the file's timeouts stay.
    paper.ca_mpc_params = config / "onboard.yaml"
    params = _ca_mpc_parameters(fleet, paper)
    assert params["smooth_inputs"] is False and params["avoid_others"] == 0
    assert params["tube_margin"] == 0.0 and "repeat_proposal" not in params
    assert params["service_timeout_s"] == 0.05 and params["comm_range"] == 2.0
    path.write_text("/uas_7/ca_mpc:\n  ros__parameters: {comm_range: 1.0}\n")
    with pytest.raises(ValueError, match=r"/uas_7/ca_mpc: uas 7 is not in the scenario"):
        _vehicle_ca_mpc_parameters(short, args)
    for text, match in (
        ("[1, 2]", "must be a mapping of node names"),
        ("/**/planner: {ros__parameters: {}}", "no entry for the CA-MPC node"),
        ("/**/ca_mpc: {tube_margin: 1}", r"/\*\*/ca_mpc: needs a ros__parameters mapping"),
        ("/**: {ros__parameters: {avoid: [1]}}", r"/\*\*.avoid: must be a scalar, got \[1\]"),
        ("/**: {ros__parameters: {tube_margin: .nan}}", r"tube_margin: must be finite, got nan"),
        (  # a typo: the node would ignore it, and the report would list it as applied
            "/**/ca_mpc: {ros__parameters: {separation_margn: 0.1}}",
            r"separation_margn: not a parameter of the CA-MPC node \(did you mean separation_m",
        ),
        ("/**: [", "while parsing"),
    ):
        path.write_text(text)
        with pytest.raises(ValueError, match=match):
            read_ca_mpc_parameters(path)
    with pytest.raises(ValueError, match="No such file"):
        read_ca_mpc_parameters(tmp_path / "none.yaml")


def test_follower_settings_reach_the_simulator_parameters():
    from l2f_sim.sim_cli import simulator_params

    def sim_params(sim):
        sc = parse_scenario(_doc(sim=sim))
        return simulator_params(sc, 5.0, 1.0, {})["/**"]["ros__parameters"]

    plain = sim_params({})
    assert plain["track_intended"] is False and plain["follow_intended"] is False
    assert plain["lateral_lead_s"] == -1.0  # the node's: from the controller's gains
    led = sim_params({"track_intended": True, "lateral_lead_s": 0.05})
    assert led["track_intended"] is True and led["lateral_lead_s"] == 0.05


def test_bad_flags_are_refused_before_anything_is_planned(tmp_path, capsys):
    from l2f_sim.sim_cli import EXIT_INPUT, main

    for flags, match in (
        (["--policy", "nosuch"], "--policy 'nosuch': unknown policy (known: greedy"),
        (["--compose", "--uas-per-host", "0"], "--uas-per-host must be >= 1, got 0"),
        (["--uas-per-host", "2"], "--uas-per-host 2 hosts UAS in one process: add --compose"),
        (["--timeout", "0"], "--timeout must be > 0 [s], got 0.0"),
        (["--timeout", "nan"], "--timeout must be > 0 [s], got nan"),
        (["--real-time-factor", "-1"], "--real-time-factor must be >= 0, got -1.0"),
    ):
        out = tmp_path / "run"
        assert main(["headon_2uas", *flags, "--out", str(out)]) == EXIT_INPUT
        assert match in capsys.readouterr().err
        assert not out.exists()  # nothing planned, nothing written


def test_a_plan_beyond_the_ca_mpc_bounds_is_named_before_the_flight(tmp_path):
    # Flown, such a plan fails 25 CA-MPC_1 solves and the pair collides.
    from l2f_sim.sim_cli import plan_beyond_bounds

    t = 0.1 * np.arange(41)
    pos = np.zeros((2, 41, 3))
    pos[0, :, 0] = 3.0 * t  # 3 m/s along x
    vel = np.zeros((2, 41, 3))
    vel[0, :, 0] = 3.0
    plan = {
        "dt": np.float64(0.1),
        "uas_ids": np.array([4, 9], dtype=np.int64),
        "positions": pos,
        "velocities": vel,
        "rho": np.array([0.1, 0.1]),
        "plan_time_s": np.zeros(2),
    }
    np.savez(tmp_path / "fast.npz", **plan)
    (line,) = plan_beyond_bounds(tmp_path / "fast.npz", {}, {})
    assert line.startswith("the plan of uas 4 reaches |v| 3.00 m/s") and "v_max 2 " in line
    assert plan_beyond_bounds(tmp_path / "fast.npz", {"v_max": 3.5}, {}) == []
    assert plan_beyond_bounds(tmp_path / "fast.npz", {"v_max": 3.5}, {4: {"v_max": 1.0}})


def test_tubes_too_thin_for_assumption_1_are_named_before_the_flight(tmp_path):
    """The warning's threshold is the physics': the exact MILP agrees on either side."""
    from l2f_core.model import DoubleIntegrator
    from l2f_deconflict.case import ConflictCase
    from l2f_deconflict.milp import solve_milp
    from l2f_sim.sim_cli import thin_tubes

    t = 0.1 * np.arange(41)
    x = np.zeros((2, 41, 6))  # head-on at 0.5 m/s each, meeting at t = 2 s
    x[0, :, 0], x[0, :, 3] = -1.0 + 0.5 * t, 0.5
    x[1, :, 0], x[1, :, 3] = 1.0 - 0.5 * t, -0.5
    x[:, :, 2] = 1.0
    found = {}
    for rho in (0.045, 0.055):
        case = ConflictCase(x[0], x[1], rho, rho, 0.1, 0.1)
        found[rho] = solve_milp(case, DoubleIntegrator(dt=0.1)).status.value
        plan = {
            "dt": np.float64(0.1),
            "uas_ids": np.array([4, 9], dtype=np.int64),
            "positions": x[:, :, :3],
            "velocities": x[:, :, 3:],
            "rho": np.array([rho, 0.3]),
            "plan_time_s": np.zeros(2),
        }
        np.savez(tmp_path / f"{rho}.npz", **plan)
    assert found == {0.045: "infeasible", 0.055: "optimal"}, found
    (line,) = thin_tubes(tmp_path / "0.045.npz", 0.1, {}, {})
    assert line.startswith("the plan of uas 4 has rho 0.045 m") and "no solution" in line
    assert thin_tubes(tmp_path / "0.055.npz", 0.1, {}, {}) == []
    # As the CA-MPCs solve it: the shipped margins ask rho - 0.02 >= (0.1 + 0.04) / 2.
    margins = {"tube_margin": 0.02, "separation_margin": 0.04}
    assert len(thin_tubes(tmp_path / "0.055.npz", 0.1, margins, {})) == 1
    own = {4: {"tube_margin": 0.0, "separation_margin": 0.0}}  # a vehicle's own settings
    assert thin_tubes(tmp_path / "0.055.npz", 0.1, margins, own) == []
    (empty,) = thin_tubes(tmp_path / "0.045.npz", 0.1, {"tube_margin": 0.05}, {})
    assert "cannot move aside" in empty


def test_a_policy_slower_than_the_service_timeout_is_named_before_the_flight():
    from l2f_sim.sim_cli import slow_policy

    (line,) = slow_policy("milp", {})
    assert line.startswith("policy milp:") and "service_timeout_s 0.05 s" in line
    assert "most conflicts" in line
    (line,) = slow_policy("milp", {"service_timeout_s": 0.5})  # above its median, below p99
    assert "the slower conflicts" in line
    assert slow_policy("milp", {"service_timeout_s": 3.0}) == []
    assert slow_policy("lstm", {}) == slow_policy("greedy", {}) == []
