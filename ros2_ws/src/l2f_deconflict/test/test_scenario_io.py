"""Round trips and rejection of bad scenario and result files."""

from __future__ import annotations

import os

import numpy as np
import pytest

from l2f_deconflict.scenario_io import (
    RESULT_KEYS,
    ResultSet,
    ScenarioSet,
    load_results,
    load_scenarios,
    non_conflicting_indices,
    save_results,
    save_scenarios,
)


def _scenario_arrays(m: int = 3, n: int = 10, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    x1 = rng.normal(size=(m, n + 1, 6))
    x2 = x1.copy()
    x2[:, :, 0] += 0.05  # 5 cm apart in x: a conflict for delta = 0.1 at every step
    return {
        "dt": np.float64(0.1),
        "delta": np.float64(0.1),
        "x1": x1,
        "x2": x2,
        "rho1": np.full(m, 0.05),
        "rho2": np.full(m, 0.06),
    }


def _result_arrays(m: int = 3, n: int = 10, seed: int = 1) -> dict:
    rng = np.random.default_rng(seed)
    return {
        "p1": rng.normal(size=(m, n + 1, 3)),
        "p2": rng.normal(size=(m, n + 1, 3)),
        "u1": rng.normal(size=(m, n, 3)),
        "u2": rng.normal(size=(m, n, 3)),
        "separated": rng.random(m) < 0.5,
        "time_s": rng.random(m),
        "rho1": np.full(m, 0.05),
        "rho2": np.full(m, 0.05),
        "u_max": np.float64(5.9),
        "v_max": np.float64(2.0),
        "policy": np.array("greedy"),
    }


def test_scenario_round_trip_is_exact_and_keeps_extras(tmp_path):
    arrays = _scenario_arrays()
    sset = ScenarioSet(extras={"family": np.array("paper"), "seed": np.int64(7)}, **arrays)
    path = save_scenarios(tmp_path / "s.npz", sset)
    back = load_scenarios(path)
    for key in ("x1", "x2", "rho1", "rho2"):
        np.testing.assert_array_equal(getattr(back, key), arrays[key])
        assert getattr(back, key).dtype == np.float64
    assert back.dt == 0.1 and back.delta == 0.1
    assert str(back.extras["family"]) == "paper" and int(back.extras["seed"]) == 7
    raw = np.load(path)
    assert raw["dt"].shape == () and raw["delta"].shape == ()
    assert sorted(raw.files) == sorted([*arrays, "family", "seed"])


def test_case_view_and_rho_override():
    sset = ScenarioSet(**_scenario_arrays())
    case = sset.case(1)
    np.testing.assert_array_equal(case.x1, sset.x1[1])
    assert (case.rho1, case.rho2, case.delta) == (0.05, 0.06, 0.1)
    over = sset.with_rho_over_delta(1.15)
    np.testing.assert_allclose(over.rho1, 0.115)
    np.testing.assert_allclose(over.rho2, 0.115)
    assert sset.subset(slice(0, 2)).n_cases == 2
    with pytest.raises(ValueError, match="case index"):
        sset.case(3)


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("dt", np.float64(0.0), "dt"),
        ("dt", np.float64(-0.1), "dt"),
        ("dt", np.int64(1), "dt.*float dtype"),
        ("dt", np.array([0.1, 0.1]), "dt.*shape"),
        ("delta", np.float64(0.0), "delta"),
        ("delta", np.float64(np.nan), "delta.*finite"),
        ("x1", np.zeros((3, 11, 6), dtype=np.float32), "x1.*dtype"),
        ("x1", np.zeros((3, 11, 3)), "x1.*shape"),
        ("x2", np.zeros((3, 12, 6)), "x2 shape"),
        ("x1", np.zeros((0, 11, 6)), "M = 0"),
        ("rho1", np.array([0.05, -0.01, 0.05]), r"rho1.*-0\.01"),
        ("rho2", np.full(2, 0.05), "rho2.*shape"),
        ("rho2", np.array([0.05, np.inf, 0.05]), "rho2.*non-finite"),
    ],
)
def test_load_scenarios_rejects_bad_values(tmp_path, key, value, match):
    arrays = _scenario_arrays()
    arrays[key] = value
    if key == "x1" and value.shape[0] == 0:
        arrays["x2"] = value
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match=match):
        load_scenarios(path)


def test_load_scenarios_rejects_nan_state_naming_index(tmp_path):
    arrays = _scenario_arrays()
    arrays["x2"][1, 4, 2] = np.nan
    np.savez(tmp_path / "nan.npz", **arrays)
    with pytest.raises(ValueError, match=r"x2.*\(1, 4, 2\)"):
        load_scenarios(tmp_path / "nan.npz")


@pytest.mark.parametrize("missing", ["dt", "delta", "x1", "x2", "rho1", "rho2"])
def test_load_scenarios_names_missing_key(tmp_path, missing):
    arrays = _scenario_arrays()
    del arrays[missing]
    np.savez(tmp_path / "m.npz", **arrays)
    with pytest.raises(ValueError, match=f"'{missing}'"):
        load_scenarios(tmp_path / "m.npz")


def test_a_plan_file_is_named_as_such(tmp_path):
    np.savez(tmp_path / "plan.npz", uas_ids=np.array([1, 2]), positions=np.zeros((2, 3, 3)))
    with pytest.raises(ValueError, match=r"plan.npz' is a plan file .*not a two-UAS conflict"):
        load_scenarios(tmp_path / "plan.npz")


def test_unreadable_files_raise_value_error(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_scenarios(tmp_path / "nope.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"this is not a zip archive")
    with pytest.raises(ValueError, match=r"is not an .npz file \(a zip archive of arrays\)"):
        load_scenarios(junk)
    cut = tmp_path / "cut.npz"
    np.savez(cut, **_scenario_arrays())
    cut.write_bytes(cut.read_bytes()[:200])  # a zip cut short
    with pytest.raises(ValueError, match="not a readable .npz file"):
        load_scenarios(cut)
    np.save(tmp_path / "single.npy", np.zeros(3))
    with pytest.raises(ValueError, match="not an .npz archive"):
        load_scenarios(tmp_path / "single.npy")
    arrays = _scenario_arrays()
    arrays["x1"] = np.empty((3, 11, 6), dtype=object)
    np.savez(tmp_path / "obj.npz", **arrays)
    with pytest.raises(ValueError, match="'x1'"):
        load_scenarios(tmp_path / "obj.npz")


def test_unreadable_extra_key_is_ignored(tmp_path):
    arrays = _scenario_arrays()
    np.savez(tmp_path / "o.npz", notes=np.array([{"a": 1}], dtype=object), **arrays)
    sset = load_scenarios(tmp_path / "o.npz")
    assert "notes" not in sset.extras and sset.n_cases == 3


def test_non_conflicting_indices_uses_definition_1():
    arrays = _scenario_arrays(m=4)
    arrays["x1"][2:, :, 0:3] = 0.0
    arrays["x2"][2:, :, 0:3] = 0.0
    arrays["x2"][2, :, 0] = 0.1  # exactly delta apart: not a conflict (strict <)
    arrays["x2"][3, :, 1] = -0.5
    arrays["x2"][3, 7, 1] = -0.099  # one conflicting step
    sset = ScenarioSet(**arrays)
    np.testing.assert_array_equal(non_conflicting_indices(sset), [2])


def test_result_round_trip_has_exactly_the_spec_keys_and_dtypes(tmp_path):
    arrays = _result_arrays()
    path = save_results(tmp_path / "r.npz", ResultSet(**arrays))
    raw = np.load(path, allow_pickle=False)
    assert sorted(raw.files) == sorted(RESULT_KEYS)
    for key in ("p1", "p2", "u1", "u2", "time_s", "rho1", "rho2", "u_max", "v_max"):
        assert raw[key].dtype == np.float64, key
    assert raw["separated"].dtype == np.bool_
    assert raw["policy"].dtype.kind == "U" and raw["policy"].shape == ()
    assert raw["u_max"].shape == () and raw["v_max"].shape == ()
    back = load_results(path)
    for key, value in arrays.items():
        got = getattr(back, key)
        if isinstance(got, (str, float)):
            assert got == value[()], key
        else:
            np.testing.assert_array_equal(got, value, err_msg=key)


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("p2", np.zeros((3, 10, 3)), "p2.*shape"),
        ("u1", np.zeros((3, 11, 3)), "u1.*shape"),
        ("separated", np.ones(3), "separated.*dtype"),
        ("time_s", np.array([0.1, -1.0, 0.1]), "time_s"),
        ("u_max", np.float64(0.0), "u_max"),
        ("v_max", np.array([2.0, 2.0]), "v_max.*shape"),
        ("policy", np.array(""), "policy"),
        ("p1", np.full((3, 11, 3), np.nan), "p1.*non-finite"),
    ],
)
def test_load_results_rejects_bad_values(tmp_path, key, value, match):
    arrays = _result_arrays()
    arrays[key] = value
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(ValueError, match=match):
        load_results(tmp_path / "bad.npz")


def test_failed_write_leaves_the_old_file_and_no_temp_file(tmp_path, monkeypatch):
    sset = ScenarioSet(**_scenario_arrays())
    save_scenarios(tmp_path / "s.npz", sset)
    real_savez = np.savez

    def half_then_fail(f, **arrays):
        f.write(b"PK\x03\x04 half an archive")  # a disk filling up mid-write
        raise OSError("No space left on device")

    monkeypatch.setattr(np, "savez", half_then_fail)
    other = ScenarioSet(**_scenario_arrays(seed=5))
    with pytest.raises(OSError, match="No space"):
        save_scenarios(tmp_path / "s.npz", other)
    monkeypatch.setattr(np, "savez", real_savez)
    np.testing.assert_array_equal(load_scenarios(tmp_path / "s.npz").x1, sset.x1)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.npz"]


def test_written_files_get_the_usual_permissions(tmp_path):
    path = save_scenarios(tmp_path / "s.npz", ScenarioSet(**_scenario_arrays()))
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask
