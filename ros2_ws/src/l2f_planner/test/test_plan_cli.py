"""Plan files round-trip per docs/file-formats.md; ``l2f plan`` exit codes and outputs."""

import copy
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from l2f_planner.mission import load_mission
from l2f_planner.plan_cli import main
from l2f_planner.plan_file import (
    MISSION_KEY,
    REQUIRED_KEYS,
    plan_mission,
    read_plan,
    write_plan,
)
from l2f_planner.robustness import robustness

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


def test_cli_writes_a_plan_file_that_round_trips(tmp_path, capsys):
    out = tmp_path / "sub" / "plan.npz"
    png = tmp_path / "plan.png"
    rc = main(
        [
            str(MISSIONS / "headon_2uas.yaml"),
            "--out",
            str(out),
            "--seed",
            "3",
            "--plot",
            str(png),
            "--workers",
            "1",
        ]
    )
    assert rc == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == str(out)
    assert png.stat().st_size > 10_000
    assert [p.name for p in out.parent.iterdir()] == ["plan.npz"]  # no temporary left over
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask  # as open() makes it, not 0600

    with np.load(out) as raw:  # the contract, read without project code
        assert set(REQUIRED_KEYS) <= set(raw.files)
        assert raw["dt"].shape == () and raw["dt"] == pytest.approx(0.1)
        assert raw["uas_ids"].dtype == np.int64 and raw["uas_ids"].tolist() == [1, 2]
        for key in ("positions", "velocities"):
            assert raw[key].dtype == np.float64 and raw[key].shape == (2, 41, 3)
        for key in ("rho", "plan_time_s"):
            assert raw[key].dtype == np.float64 and raw[key].shape == (2,)
        assert raw["mode"] == "independent" and raw["seed"] == 3

    plan = read_plan(out)
    mission = load_mission(MISSIONS / "headon_2uas.yaml")
    for j, u in enumerate(mission.uas):
        assert plan.rho[j] == pytest.approx(robustness(u.formula, plan.positions[j]))
        np.testing.assert_allclose(plan.positions[j, 0], u.position0)
    assert np.all(plan.plan_time_s > 0)
    # write -> read -> write -> read is the identity
    again = tmp_path / "again.npz"
    arrays = {k: getattr(plan, k) for k in REQUIRED_KEYS} | plan.extra
    write_plan(again, arrays)
    back = read_plan(again)
    for key in REQUIRED_KEYS:
        np.testing.assert_array_equal(getattr(back, key), getattr(plan, key))
    assert back.extra.keys() == plan.extra.keys()
    # The mission travels in the file: its formulas give the plan's rho again.
    kept = plan_mission(back)
    assert kept.name == "headon_2uas" and kept.uas_ids.tolist() == [1, 2]
    for j, u in enumerate(kept.uas):
        assert robustness(u.formula, plan.positions[j]) == pytest.approx(plan.rho[j])


def test_cli_centralised_unsatisfiable_and_invalid(tmp_path, capsys):
    doc = (MISSIONS / "headon_2uas.yaml").read_text()
    far = tmp_path / "far.yaml"
    # the east goal moved 30 m away: UAS 1 cannot make it in 4 s
    far.write_text(
        doc.replace(
            "goal_east: {lo: [1.3, -0.2, 0.8], hi: [1.7, 0.2, 1.2]",
            "goal_east: {lo: [31.3, -0.2, 0.8], hi: [31.7, 0.2, 1.2]",
        ).replace("hi: [2.5, 1.5, 2.5]", "hi: [40.0, 1.5, 2.5]")
    )
    out = tmp_path / "far.npz"
    assert main([str(far), "--out", str(out), "--centralised"]) == 1
    assert "not_satisfied" in capsys.readouterr().out
    plan = read_plan(out)
    # centralised max-min: the impossible mission dominates the joint robustness
    assert plan.rho[0] < 0 and plan.extra["rho_mission"] < 0
    assert plan.extra["status"][0] == "not_satisfied"
    # planned independently, the other UAS still meets its own mission
    assert main([str(far), "--out", str(out), "--workers", "1"]) == 1
    capsys.readouterr()
    plan = read_plan(out)
    assert plan.rho[0] < 0 < plan.rho[1]
    assert plan.extra["status"].tolist() == ["not_satisfied", "satisfied"]

    bad = tmp_path / "bad.yaml"
    bad.write_text(
        doc.replace(
            "interval: [0, 4], formula: {in: goal_west}",
            "interval: [0, 5], formula: {in: goal_west}",
        )
    )
    assert main([str(bad), "--out", str(tmp_path / "bad.npz")]) == 2
    err = capsys.readouterr().err
    assert "uas[1].mission.eventually.interval: reaches 5 s" in err
    assert not (tmp_path / "bad.npz").exists()


def test_a_plan_files_mission_must_be_the_plans(tmp_path, capsys):
    assert main([str(MISSIONS / "headon_2uas.yaml"), "--out", str(tmp_path / "p.npz")]) == 0
    capsys.readouterr()
    plan = read_plan(tmp_path / "p.npz")
    doc = yaml.safe_load(str(plan.extra[MISSION_KEY]))
    other_ids = copy.deepcopy(doc)
    other_ids["uas"][1]["id"] = 7
    longer = copy.deepcopy(doc) | {"duration": 5.0}
    for value, match in (
        (yaml.safe_dump(other_ids), r"vehicles \[1, 7\] are not the plan's uas_ids \[1, 2\]"),
        (yaml.safe_dump(longer), r"dt 0.1 s and N 50 are not the plan's 0.1 s and 40"),
        ("dt: [0.1", r"mission_yaml: not valid YAML"),
        (yaml.safe_dump(doc | {"dt": -0.1}), r"mission_yaml: dt: must be > 0"),
        (np.array([1.0, 2.0]), r"mission_yaml must be a string \(\), got dtype float64"),
    ):
        with pytest.raises(ValueError, match=match):
            plan_mission(_with_mission(plan, np.asarray(value)))
    assert plan_mission(_with_mission(plan, None)) is None  # a plan from elsewhere needs none


def _with_mission(plan, mission_yaml):
    """``plan`` with its ``mission_yaml`` replaced (None: removed)."""
    extra = {k: v for k, v in plan.extra.items() if k != MISSION_KEY}
    if mission_yaml is not None:
        extra[MISSION_KEY] = mission_yaml
    return replace(plan, extra=extra)


def test_python_dash_m_entry_point(tmp_path):
    out = tmp_path / "p.npz"
    src = Path(__file__).resolve().parents[2]
    env_path = f"{src / 'l2f_core'}:{src / 'l2f_planner'}:{src / 'l2f_deconflict'}"
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "l2f_planner.plan_cli",
            str(MISSIONS / "crossing_2uas.yaml"),
            "--out",
            str(out),
            "--workers",
            "1",
        ],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": env_path},
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    assert "conflicts (delta=0.1 m): 1-2" in res.stdout
    assert read_plan(out).positions.shape == (2, 41, 3)


def test_a_bad_plan_file_is_refused_naming_the_key_and_value(tmp_path):
    good = {
        "dt": np.float64(0.1),
        "uas_ids": np.array([1, 2], dtype=np.int64),
        "positions": np.zeros((2, 3, 3)),
        "velocities": np.zeros((2, 3, 3)),
        "rho": np.array([0.1, -0.02]),  # a negative rho (a mission not met) is a plan
        "plan_time_s": np.zeros(2),
    }
    write_plan(tmp_path / "good.npz", good)
    assert read_plan(tmp_path / "good.npz").rho[1] == -0.02
    nan = good["positions"].copy()
    nan[1, 2, 0] = np.nan
    for change, match in (
        ({"positions": nan}, r"positions holds a non-finite value .*nan.* at index \(1, 2, 0\)"),
        ({"dt": np.float64(0.0)}, r"dt must be a finite number > 0 \[s\], got"),
        ({"uas_ids": np.array([3, 3])}, r"uas_ids must be distinct integers, got \[3, 3\]"),
        ({"rho": np.array(["a", "b"])}, "rho must be numbers, got dtype <U1"),
    ):
        path = tmp_path / "bad.npz"
        np.savez(path, **(good | change))
        with pytest.raises(ValueError, match=match):
            read_plan(path)
        with pytest.raises(ValueError, match=match):
            write_plan(tmp_path / "never.npz", good | change)
        assert not (tmp_path / "never.npz").exists()  # nothing written half
    text = tmp_path / "text.npz"
    text.write_text("dt: 0.1\n")
    with pytest.raises(ValueError, match=r"not a plan file: an .npz \(zip archive"):
        read_plan(text)


def test_a_shipped_mission_is_planned_by_its_name(tmp_path, capsys):
    assert main(["crossing_2uas", "--out", str(tmp_path / "c.npz"), "--workers", "1"]) == 0
    assert plan_mission(read_plan(tmp_path / "c.npz")).name == "crossing_2uas"
    assert main(["nosuch_mission", "--out", str(tmp_path / "n.npz")]) == 2
    err = capsys.readouterr().err
    assert "no shipped mission of that name (shipped: case_study_4uas, crossing_2uas" in err
