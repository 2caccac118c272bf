"""``./l2f fleet``: the files and keys of shared/spec/fleet-runs.md, bad input, resuming."""

import json

import numpy as np
import pytest

from l2f_core.files import atomic_savez
from l2f_sim.lockstep import cli
from l2f_sim.lockstep.generators import parse_generator

pytestmark = pytest.mark.fleet

RUN_KEYS = {
    "seed", "uas", "flown", "min_separation_m", "time_below_delta_s", "reached",
    "missions_kept", "completion_s", "plan_duration_s", "deadlock", "cpu_ms_per_uas_cycle",
    "messages_per_uas_s", "bytes_per_uas_s",
}  # fmt: skip


def _flown_is_per_spec(path, uas):
    with np.load(path, allow_pickle=False) as f:
        assert set(f.files) == {"t", "uas_ids", "positions", "delta"}
        t, ids, pos, delta = f["t"], f["uas_ids"], f["positions"], f["delta"]
    assert t.dtype == np.float64 and t.ndim == 1 and np.max(np.diff(t)) <= 0.02 + 1e-12
    assert ids.dtype == np.int64 and ids.shape == (uas,)
    assert pos.dtype == np.float64 and pos.shape == (uas, len(t), 3)
    assert delta.dtype == np.float64 and delta.shape == ()
    return float(delta)


def test_a_generated_fleet_writes_fleet_json_and_flown_files_per_spec(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["circle_swap:n=4", "--method", "orca", "--seeds", "2", "--out", str(out)]
    assert cli.main([*argv, "--workers", "2"]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == str(out)
    doc = json.loads((out / "fleet.json").read_text())
    assert {"scenario", "method", "delta", "runs", "summary"} <= set(doc)
    assert doc["method"] == "orca" and doc["delta"] == 0.1
    assert doc["scenario"].startswith("circle_swap:n=4,")
    assert set(doc["summary"]) >= {"runs", "separated", "all_reached", "deadlocks"}
    assert doc["summary"]["runs"] == 2
    for k, run in enumerate(doc["runs"]):
        assert RUN_KEYS <= set(run) and run["seed"] == k and run["uas"] == 4
        assert set(run["cpu_ms_per_uas_cycle"]) == {"p50", "p99", "max"}
        assert run["flown"] == f"flown_seed{k}.npz"
        assert _flown_is_per_spec(out / run["flown"], 4) == 0.1
    # Resumed: the stored runs are read back, not flown again.
    stamp = (out / "flown_seed0.npz").stat().st_mtime_ns
    assert cli.main([*argv, "--seeds", "3", "--workers", "1"]) == 0
    assert (out / "flown_seed0.npz").stat().st_mtime_ns == stamp
    assert json.loads((out / "fleet.json").read_text())["summary"]["runs"] == 3


def test_a_plan_file_and_several_methods_side_by_side(tmp_path, capsys):
    plans = parse_generator("circle_swap:n=4").plans(0)
    ids = np.array([7, 8, 9, 10], dtype=np.int64)
    pos = np.stack([plans[u].states[:, 0:3] for u in sorted(plans)])
    vel = np.stack([plans[u].states[:, 3:6] for u in sorted(plans)])
    plan = tmp_path / "plan.npz"
    atomic_savez(
        plan,
        {"dt": np.float64(0.1), "uas_ids": ids, "positions": pos, "velocities": vel,
         "rho": np.full(4, 0.2), "plan_time_s": np.zeros(4), "delta": np.float64(0.12)},
    )  # fmt: skip
    out = tmp_path / "cmp"
    assert cli.main([str(plan), "--method", "none,pairwise", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "| plan.npz | 4 | none |" in printed and "| plan.npz | 4 | pairwise |" in printed
    for m in ("none", "pairwise"):
        doc = json.loads((out / m / "fleet.json").read_text())
        assert doc["method"] == m and doc["delta"] == 0.12
        assert _flown_is_per_spec(out / m / "flown_seed0.npz", 4) == 0.12
        with np.load(out / m / "flown_seed0.npz") as f:
            assert f["uas_ids"].tolist() == [7, 8, 9, 10]
    rows = json.loads((out / "comparison.json").read_text())["rows"]
    assert [r["method"] for r in rows] == ["none", "pairwise"]
    assert (out / "comparison.png").stat().st_size > 0
    none, pairwise = rows
    assert none["separated"] == 0.0 and pairwise["min_separation_m"] > none["min_separation_m"]


def test_physics_runs_are_named_and_not_taken_for_the_model_runs(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["circle_swap:n=4", "--method", "orca", "--out", str(out), "--workers", "1"]
    assert cli.main(argv) == 0
    assert json.loads((out / "fleet.json").read_text())["vehicles"] == "model"
    assert cli.main([*argv, "--physics"]) == 0
    doc = json.loads((out / "fleet.json").read_text())
    assert doc["vehicles"] == "physics"
    _flown_is_per_spec(out / "flown_seed0.npz", 4)
    with np.load(out / "flown_seed0.npz") as f:
        assert np.allclose(np.diff(f["t"]), 1 / 60)  # flown again, by PyBullet


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["circle_swap:n=4", "--method", "orca,nope"], "--method"),
        (["circle_swap:n=4", "--method", ""], "--method"),
        (["circle_swap:n=4", "--seeds", "0"], "--seeds"),
        (["circle_swap:n=4", "--delay-ms", "-5"], "--delay-ms"),
        (["circle_swap:n=4", "--loss", "1.0"], "--loss"),
        (["circle_swap:n=4", "--workers", "0"], "--workers"),
        (["circle_swap:n=4,radius=x"], "circle_swap.radius"),
        (["no_such_generator"], "scenario"),
        (["missing.npz"], "scenario"),
    ],
)
def test_bad_input_is_refused_naming_the_field_and_writes_nothing(tmp_path, capsys, argv, field):
    out = tmp_path / "never"
    assert cli.main([*argv, "--out", str(out)]) == 2
    assert field in capsys.readouterr().err
    assert not out.exists()


def test_a_file_that_is_not_a_plan_file_is_refused(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    assert cli.main([str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "scenario" in capsys.readouterr().err and not (tmp_path / "o").exists()
