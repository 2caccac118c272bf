"""The conflict generator: reproducible, always conflicting, faithful to its documented cubes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from l2f_core.model import DoubleIntegrator
from l2f_deconflict.scenario_io import load_scenarios, non_conflicting_indices
from l2f_deconflict.scenarios import FAMILIES, FamilyConfig, generate
from l2f_deconflict.scenarios_cli import main as scenarios_main

COUNT = 40


@pytest.fixture(scope="module", params=sorted(FAMILIES))
def generated(request):
    return FAMILIES[request.param], generate(request.param, COUNT, seed=3)


def _min_sep(p1, p2):
    return np.min(np.max(np.abs(p1 - p2), axis=-1), axis=-1)


def test_same_seed_same_cases_other_seed_other_cases():
    a = generate("paper", 25, seed=11)
    b = generate("paper", 25, seed=11)
    c = generate("paper", 25, seed=12)
    np.testing.assert_array_equal(a.x1, b.x1)
    np.testing.assert_array_equal(a.x2, b.x2)
    assert not np.allclose(a.x1, c.x1)
    # A smaller count is a prefix of a larger one with the same seed.
    np.testing.assert_array_equal(generate("paper", 10, seed=11).x1, a.x1[:10])


def test_every_case_is_a_conflict_as_planned_and_as_flown(generated):
    cfg, sset = generated
    assert sset.n_cases == COUNT and sset.n_steps == 40
    assert non_conflicting_indices(sset).size == 0
    model = DoubleIntegrator(dt=cfg.dt)
    f1, f2 = model.replay_plan(sset.x1), model.replay_plan(sset.x2)
    assert np.all(_min_sep(f1[..., :3], f2[..., :3]) < cfg.delta)
    # Nothing before min_first_conflict_s: step 0 cannot be changed by any method.
    k_min = round(cfg.min_first_conflict_s / cfg.dt)
    for p1, p2 in ((sset.x1, sset.x2), (f1, f2)):
        early = np.max(np.abs(p1[:, :k_min, :3] - p2[:, :k_min, :3]), axis=-1)
        assert np.all(early >= cfg.delta)
    # A UAS that keeps its plan is admissible: bounds hold as flown.
    for x in (sset.x1, sset.x2):
        assert np.all(np.abs(model.plan_inputs(x)) <= cfg.u_max)
        assert np.all(np.abs(model.replay_plan(x)[..., 3:]) <= cfg.v_max)


def test_rest_to_rest_and_waypoints_in_their_cubes(generated):
    cfg, sset = generated
    centres = sset.extras["cube_centres"]  # (M, uas, initial/final, 3)
    frac = sset.extras["collision_fraction"]
    c = np.asarray(cfg.collision_point)
    for j, x in enumerate((sset.x1, sset.x2)):
        np.testing.assert_array_equal(x[:, 0, 3:], 0.0)  # initial velocity zero
        np.testing.assert_allclose(x[:, -1, 3:], 0.0, atol=1e-12)  # rest at the end
        tol = cfg.cube_half_m + 1e-12
        assert np.all(np.abs(x[:, 0, :3] - centres[:, j, 0]) <= tol)
        assert np.all(np.abs(x[:, -1, :3] - centres[:, j, 1]) <= tol)
        # The centres' segment meets the fixed collision point at the recorded fraction.
        on_line = centres[:, j, 0] + frac[:, None] * (centres[:, j, 1] - centres[:, j, 0])
        np.testing.assert_allclose(on_line, np.broadcast_to(c, on_line.shape), atol=1e-12)
        leg = np.linalg.norm(centres[:, j, 1] - centres[:, j, 0], axis=-1)
        lo, hi = cfg.leg1_m if j == 0 else cfg.leg2_m
        assert np.all((leg >= lo - 1e-12) & (leg <= hi + 1e-12))
    lo, hi = cfg.collision_fraction
    in_range = (frac >= lo) & (frac <= hi)
    if cfg.fraction_mirror:
        in_range |= (1.0 - frac >= lo) & (1.0 - frac <= hi)
    assert np.all(in_range)


def test_straight_legs_are_the_closed_form_min_jerk():
    sset = generate("paper", 5, seed=0)
    tau = np.arange(41) / 40.0
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    for x in (sset.x1, sset.x2):
        a, b = x[:, 0, None, :3], x[:, -1, None, :3]
        np.testing.assert_allclose(x[:, :, :3], a + (b - a) * s[None, :, None], atol=1e-12)
        ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / 4.0
        np.testing.assert_allclose(x[:, :, 3:], (b - a) * ds[None, :, None], atol=1e-12)


def test_multileg_via_points_lie_in_their_cubes():
    cfg = FAMILIES["hard_multileg"]
    sset = generate(cfg, 20, seed=4)
    seg = sset.n_steps // (cfg.via_points + 1)
    centres = sset.extras["cube_centres"]
    for j, x in enumerate((sset.x1, sset.x2)):
        a, b = centres[:, j, 0], centres[:, j, 1]
        for i in range(1, cfg.via_points + 1):
            nominal = a + i / (cfg.via_points + 1) * (b - a)
            assert np.all(np.abs(x[:, i * seg, :3] - nominal) <= cfg.via_half_m + 1e-12)
        # Velocity at a via point: central difference of its neighbouring waypoints.
        w = x[:, ::seg, :3]
        t_seg = seg * sset.dt
        for i in range(1, cfg.via_points + 1):
            want = (w[:, i + 1] - w[:, i - 1]) / (2 * t_seg)
            np.testing.assert_allclose(x[:, i * seg, 3:], want, atol=1e-12)


def _closest_approach_stats(sset):
    """Median relative speed [m/s] and median second-largest |z| component [m] at the
    step of closest approach."""
    z = sset.x1[..., :3] - sset.x2[..., :3]
    w = sset.x1[..., 3:] - sset.x2[..., 3:]
    k = np.argmin(np.max(np.abs(z), axis=-1), axis=1)
    i = np.arange(sset.n_cases)
    offset = np.sort(np.abs(z[i, k]), axis=1)[:, 1]
    return np.median(np.linalg.norm(w[i, k], axis=1)), np.median(offset)


def test_hard_families_have_the_documented_geometry():
    # HARD = small lateral offsets and moderate relative speeds at the closest approach.
    speed, offset = _closest_approach_stats(generate("paper", 200, 1))
    assert speed > 1.5 and offset > 0.03
    for name in [f for f in FAMILIES if f.startswith("hard_")]:
        speed, offset = _closest_approach_stats(generate(name, 200, 1))
        assert 0.3 < speed < 1.5 and offset < 0.03, name


def test_bad_arguments_are_value_errors():
    with pytest.raises(ValueError, match="family"):
        generate("no_such_family", 3, 0)
    with pytest.raises(ValueError, match="count"):
        generate("paper", 0, 0)
    with pytest.raises(ValueError, match="seed"):
        generate("paper", 3, -1)
    with pytest.raises(ValueError, match="horizon_s"):
        FamilyConfig(name="odd", description="", horizon_s=4.05)
    with pytest.raises(ValueError, match="collision_fraction"):
        FamilyConfig(name="odd", description="", collision_fraction=(0.2, 1.2))
    impossible = FamilyConfig(
        name="far",
        description="",
        leg1_m=(3, 3),
        cube_half_m=0.0,
        collision_point=(0, 0, 0),
        heading2_deg=(90, 90),
        collision_fraction=(0.5, 0.5),
        min_first_conflict_s=3.9,
    )
    with pytest.raises(ValueError, match="accepted only 0"):
        generate(impossible, 3, 0, max_candidates=1024)


def test_cli_writes_a_readable_file_with_family_and_seed(tmp_path, capsys):
    out = tmp_path / "sub" / "s.npz"
    rc = scenarios_main(["--family", "head_on", "--count", "7", "--seed", "5", "--out", str(out)])
    assert rc == 0
    sset = load_scenarios(out)
    assert sset.n_cases == 7
    assert str(sset.extras["family"]) == "head_on" and int(sset.extras["seed"]) == 5
    assert json.loads(str(sset.extras["family_config"]))["name"] == "head_on"
    np.testing.assert_array_equal(sset.x1, generate("head_on", 7, 5).x1)
    assert str(out) in capsys.readouterr().out
    assert scenarios_main(["--family", "nope", "--count", "1", "--out", str(out)]) != 0
