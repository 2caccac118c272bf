"""Mission files: the shipped missions parse to the paper's formulas; bad entries are named."""

import copy
from pathlib import Path

import numpy as np
import pytest

from l2f_planner.mission import RegionKind, load_mission, parse_mission
from l2f_planner.robustness import robustness
from l2f_planner.stl import Always, And, Eventually, InBox, Not, Separated

MISSIONS = Path(__file__).resolve().parents[1] / "missions"

BASE = {
    "dt": 0.1,
    "duration": 4.0,
    "delta": 0.1,
    "regions": {
        "A": {"lo": [0, 0, 0], "hi": [1, 1, 1], "kind": "goal"},
        "B": {"lo": [2, 0, 0], "hi": [3, 1, 1]},
    },
    "uas": [
        {
            "initial": {"position": [0, 0, 0]},
            "mission": {"eventually": {"interval": [0, 4], "formula": {"in": "A"}}},
        },
        {
            "initial": {"position": [1, 0, 0]},
            "mission": {
                "and": [
                    {"eventually": {"interval": [0, 2], "formula": {"in": "A"}}},
                    {"eventually": {"interval": [2, 4], "formula": {"in": "B"}}},
                ]
            },
        },
        {
            "initial": {"position": [2, 0, 0]},
            "mission": {"always": {"interval": [0, 4], "formula": {"not": {"in": "B"}}}},
        },
    ],
}


@pytest.mark.parametrize(
    "name", ["case_study_4uas", "reach_avoid_2uas", "headon_2uas", "crossing_2uas"]
)
def test_shipped_missions_parse(name):
    m = load_mission(MISSIONS / f"{name}.yaml")
    assert m.name == name
    assert m.n_steps == round(m.duration_s / m.dt)
    assert len(set(m.uas_ids.tolist())) == len(m.uas)
    for u in m.uas:
        assert u.formula.horizon <= m.n_steps


def test_case_study_formula_is_the_papers():
    m = load_mission(MISSIONS / "case_study_4uas.yaml")
    assert (m.dt, m.duration_s, m.delta, len(m.uas)) == (0.1, 4.0, 0.1, 4)
    regions = {r.name: r for r in m.regions}
    wall = regions["wall"].box
    assert regions["wall"].kind is RegionKind.UNSAFE
    for j, u in enumerate(m.uas):
        goal = regions[f"goal_{j + 1}"].box
        # phi_j = F_[0,4] goal_j  and  G_[0,4] not wall  (and the arena)
        assert isinstance(u.formula, And)
        assert Eventually(InBox(goal), 0, 40) in u.formula.args
        assert Always(Not(InBox(wall)), 0, 40) in u.formula.args
        # start west of the wall, goal east of it, north-south order reversed
        assert u.position0[0] < wall.lo[0] and goal.lo[0] > wall.hi[0]
        assert np.sign(u.position0[1]) == -np.sign(goal.centre[1])
    joint = m.joint_formula()
    seps = [a for a in joint.args if isinstance(a, Always) and isinstance(a.arg, Separated)]
    assert len(seps) == 6 and all(s.arg.delta == 0.1 and s.b == 40 for s in seps)


def test_sequenced_mission_visit_a_then_b():
    m = parse_mission(BASE)
    f = m.uas[1].formula
    n = m.n_steps
    p = np.tile([5.0, 5.0, 5.0], (n + 1, 1))
    p[10] = [0.5, 0.5, 0.5]  # in A at 1 s
    p[30] = [2.5, 0.5, 0.5]  # in B at 3 s
    assert robustness(f, p) > 0
    q = p.copy()
    q[10] = q[0]
    q[35] = [0.5, 0.5, 0.5]  # in A only at 3.5 s: too late
    assert robustness(f, q) < 0


def _broken(path, value):
    doc = copy.deepcopy(BASE)
    node = doc
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return doc


@pytest.mark.parametrize(
    "path, value, where",
    [
        (["uas", 2, "mission"], {"until": {}}, r"uas\[2\]\.mission: unknown operator 'until'"),
        (
            ["uas", 1, "mission", "and", 1, "eventually", "interval"],
            [3, 2],
            r"uas\[1\]\.mission\.and\[1\]\.eventually\.interval: is reversed",
        ),
        (
            ["uas", 1, "mission", "and", 0, "eventually", "interval"],
            [-1, 2],
            r"uas\[1\]\.mission\.and\[0\]\.eventually\.interval: must not be negative",
        ),
        (
            ["uas", 0, "mission", "eventually", "interval"],
            [0, 0.05],
            r"uas\[0\]\.mission\.eventually\.interval: 0\.05 s is not a multiple of dt",
        ),
        (
            ["uas", 1, "mission", "and", 1, "eventually", "interval"],
            [2, 5],
            r"uas\[1\]\.mission\.and\[1\]\.eventually\.interval: reaches 5 s .*beyond the "
            r"duration 4 s",
        ),
        (
            # nesting: F_[0,2] (A and F_[0,3] B) reaches 5 s although each interval fits
            ["uas", 0, "mission"],
            {
                "eventually": {
                    "interval": [0, 2],
                    "formula": {
                        "and": [
                            {"in": "A"},
                            {"eventually": {"interval": [0, 3], "formula": {"in": "B"}}},
                        ]
                    },
                }
            },
            r"uas\[0\]\.mission\.eventually\.formula\.and\[1\]\.eventually\.interval: "
            r"reaches 5 s",
        ),
        (
            ["uas", 2, "mission", "always", "formula", "not", "in"],
            "C",
            r"uas\[2\]\.mission\.always\.formula\.not\.in: unknown region 'C'",
        ),
        (["regions", "B", "hi"], [3, 0, 1], r"regions\.B\.hi: .*axis 1 has lo=0\.0, hi=0\.0"),
        (["regions", "B", "hi"], [1, 1, 1], r"regions\.B\.hi: .*axis 0 has lo=2\.0, hi=1\.0"),
        (["regions", "A", "lo"], [0, 0], r"regions\.A\.lo: must be a list of 3 numbers"),
        (["regions", "A", "kind"], "lava", r"regions\.A\.kind: unknown kind 'lava'"),
        (
            ["uas", 0, "initial", "position"],
            [0, float("nan"), 0],
            r"uas\[0\]\.initial\.position\[1\]: must be a finite number",
        ),
        (
            ["uas", 0, "initial", "velocity"],
            [3.0, 0, 0],
            r"uas\[0\]\.initial\.velocity: .* exceeds v_max",
        ),
        (["uas", 1, "mission", "and"], [], r"uas\[1\]\.mission\.and: needs a non-empty list"),
        (["uas", 0, "dt"], 0.05, r"uas\[0\]\.dt: 0\.05 differs from the mission's 0\.1"),
        (["uas", 0, "colour"], "red", r"uas\[0\]\.colour: unknown key"),
        (["duration"], 4.05, r"duration: 4\.05 s is not a multiple of dt"),
        (["delta"], -0.1, r"delta: must be > 0"),
        (["uas", 0, "initial"], KeyError, r"uas\[0\]\.initial: is required"),
    ],
)
def test_invalid_entries_are_named(path, value, where):
    with pytest.raises(ValueError, match=where):
        parse_mission(_broken(path, value))


def test_duplicate_ids_and_obstacle_names():
    doc = copy.deepcopy(BASE)
    doc["uas"][0]["id"] = 7
    doc["uas"][2]["id"] = 7
    with pytest.raises(ValueError, match=r"uas\[2\]\.id: duplicate id 7 \(also uas\[0\]\)"):
        parse_mission(doc)
    doc = copy.deepcopy(BASE)
    doc["obstacles"] = ["B", "wall"]
    with pytest.raises(ValueError, match=r"obstacles\[1\]: unknown region 'wall'"):
        parse_mission(doc)


def test_shared_obstacles_are_added_to_every_uas():
    doc = copy.deepcopy(BASE)
    doc["obstacles"] = ["B"]
    m = parse_mission(doc)
    b = {r.name: r.box for r in m.regions}["B"]
    for u in m.uas:
        assert Always(Not(InBox(b)), 0, 40) in u.formula.args


def test_load_mission_reports_bad_yaml(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("dt: [0.1\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        load_mission(path)
