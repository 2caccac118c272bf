"""The independent verifier: exact physics, each violation caught, correct results accepted."""

from __future__ import annotations

import numpy as np
import pytest

from l2f_core.model import DoubleIntegrator
from l2f_deconflict.registry import make_pipeline
from l2f_deconflict.scenario_io import ResultSet, ScenarioSet, save_results, save_scenarios
from l2f_deconflict.scenarios import generate
from l2f_deconflict.verify import TOLERANCE, resimulate, verify_arrays, verify_files

DT, DELTA = 0.1, 0.1


def _hover_pair(gap: float = 0.12, n: int = 20):
    x1 = np.zeros((1, n + 1, 6))
    x2 = np.zeros((1, n + 1, 6))
    x2[..., 0] = gap
    return x1, x2


def _check(x1, x2, p1, p2, u1, u2, rho=0.05, u_max=5.9, v_max=2.0):
    m = x1.shape[0]
    return verify_arrays(
        dt=DT,
        delta=DELTA,
        x1=x1,
        x2=x2,
        p1=p1,
        p2=p2,
        u1=u1,
        u2=u2,
        rho1=np.full(m, rho),
        rho2=np.full(m, rho),
        u_max=u_max,
        v_max=v_max,
    )


def test_constant_acceleration_matches_the_closed_form():
    a = np.array([0.7, -1.3, 2.0])
    u = np.broadcast_to(a, (1, 30, 3))
    x0 = np.array([[1.0, 2.0, 3.0, 0.5, 0.0, -0.2]])
    p, v = resimulate(x0, u, DT)
    t = np.arange(31)[:, None] * DT
    np.testing.assert_allclose(p[0], x0[0, :3] + x0[0, 3:] * t + 0.5 * a * t**2, atol=1e-12)
    np.testing.assert_allclose(v[0], x0[0, 3:] + a * t, atol=1e-12)


def test_step_loop_agrees_with_the_models_vectorised_rollout():
    rng = np.random.default_rng(2)
    x0 = rng.normal(size=(5, 6))
    u = rng.uniform(-5.9, 5.9, size=(5, 40, 3))
    p, v = resimulate(x0, u, DT)
    xs = DoubleIntegrator(dt=DT).simulate(x0, u)
    np.testing.assert_allclose(p, xs[..., :3], atol=1e-10)
    np.testing.assert_allclose(v, xs[..., 3:], atol=1e-10)


def test_hovering_pair_at_a_safe_gap_is_accepted():
    x1, x2 = _hover_pair(0.12)
    u = np.zeros((1, 20, 3))
    rep = _check(x1, x2, x1[..., :3], x2[..., :3], u, u)
    v = rep.verdicts[0]
    assert v.separated and v.reasons == ()
    assert v.min_separation_m == pytest.approx(0.12, abs=1e-15)
    assert v.position_error_m == 0.0 and v.tube_excess_m == -0.05
    assert v.input_excess == -5.9 and v.velocity_excess == -2.0


def test_separation_at_delta_passes_within_tolerance_is_borderline_below_fails():
    # (gap, verdict, exact verdict): claims that agree are {True} / {True, False} / {False}.
    for gap, ok, exact in (
        (DELTA, True, True),
        (DELTA - 0.5 * TOLERANCE, True, False),
        (DELTA - 3 * TOLERANCE, False, False),
    ):
        x1, x2 = _hover_pair(gap)
        u = np.zeros((1, 20, 3))
        rep = _check(x1, x2, x1[..., :3], x2[..., :3], u, u)
        v = rep.verdicts[0]
        assert (v.separated, v.separated_exact) == (ok, exact), gap
        assert v.borderline == (ok and not exact)
        assert rep.disagreements(np.array([True])).size == (0 if ok else 1)
        assert rep.disagreements(np.array([False])).size == (1 if exact else 0)
        if not ok:
            assert "separation" in v.reasons[0]


@pytest.fixture(scope="module")
def solved():
    """Ten paper-like conflicts resolved by the project's greedy pipeline at rho/delta 1.15."""
    sset = generate("paper", 10, seed=21).with_rho_over_delta(1.15)
    model = DoubleIntegrator(dt=sset.dt)
    pipe = make_pipeline("greedy", model)
    res = [pipe.resolve(sset.case(i)) for i in range(sset.n_cases)]
    sep = np.array([r.separated for r in res])
    assert sep.sum() >= 5  # enough correct results to tamper with
    i = int(np.flatnonzero(sep)[0])
    r = res[i]
    return (
        sset.subset([i]),
        {
            "p1": r.x1[None, :, :3].copy(),
            "p2": r.x2[None, :, :3].copy(),
            "u1": r.u1[None].copy(),
            "u2": r.u2[None].copy(),
        },
        sset,
        res,
    )


def _verify(sset: ScenarioSet, arrays, **over):
    kw = dict(
        dt=sset.dt,
        delta=sset.delta,
        x1=sset.x1,
        x2=sset.x2,
        rho1=sset.rho1,
        rho2=sset.rho2,
        u_max=5.9,
        v_max=2.0,
        **arrays,
    )
    kw.update(over)
    return verify_arrays(**kw).verdicts[0]


def test_project_verdicts_agree_with_the_verifier(solved):
    _, _, sset, res = solved
    rep = verify_arrays(
        dt=sset.dt, delta=sset.delta, x1=sset.x1, x2=sset.x2,
        p1=np.stack([r.x1[:, :3] for r in res]), p2=np.stack([r.x2[:, :3] for r in res]),
        u1=np.stack([r.u1 for r in res]), u2=np.stack([r.u2 for r in res]),
        rho1=sset.rho1, rho2=sset.rho2, u_max=5.9, v_max=2.0,
    )  # fmt: skip
    assert rep.disagreements(np.array([r.separated for r in res])).size == 0


def test_correct_result_is_accepted(solved):
    one, arrays, _, _ = solved
    v = _verify(one, arrays)
    assert v.separated, v.reasons
    assert v.position_error_m < 1e-9 and v.min_separation_m >= one.delta


def test_moved_position_is_caught(solved):
    one, arrays, _, _ = solved
    moved = {**arrays, "p1": arrays["p1"].copy()}
    moved["p1"][0, 17, 1] += 2e-4
    v = _verify(one, moved)
    assert not v.separated and "positions differ" in v.reasons[0]
    assert v.position_error_m == pytest.approx(2e-4, rel=1e-3)
    nudged = {**arrays, "p1": arrays["p1"].copy()}
    nudged["p1"][0, 17, 1] += 0.5 * TOLERANCE  # within tolerance: still accepted
    assert _verify(one, nudged).separated


def test_input_over_the_bound_is_caught(solved):
    one, arrays, _, _ = solved
    u_peak = max(np.abs(arrays["u1"]).max(), np.abs(arrays["u2"]).max())
    v = _verify(one, arrays, u_max=u_peak - 0.01)
    assert not v.separated and v.reasons == (v.reasons[0],)
    assert "input exceeds u_max" in v.reasons[0]
    # A real over-bound input, re-simulated consistently, is caught as well.
    u1 = arrays["u1"].copy()
    u1[0, -1, 2] = 6.5
    x = DoubleIntegrator(dt=one.dt).simulate(one.x1[0, 0], u1[0])
    v = _verify(one, {**arrays, "u1": u1, "p1": x[None, :, :3]})
    assert any("input exceeds" in r for r in v.reasons)


def test_velocity_over_the_bound_is_caught(solved):
    one, arrays, _, _ = solved
    v = _verify(one, arrays, v_max=1.0)
    assert not v.separated and any("velocity exceeds" in r for r in v.reasons)


def test_tube_exit_is_caught(solved):
    one, arrays, _, _ = solved
    # Push UAS 1 upwards by a constant extra 0.1 m/s^2: 0.8 m off its plan after 4 s.
    u1 = np.clip(arrays["u1"] + np.array([0.0, 0.0, 0.1]), -5.9, 5.9)  # stay within u_max
    x = DoubleIntegrator(dt=one.dt).simulate(one.x1[0, 0], u1[0])
    v = _verify(one, {**arrays, "u1": u1, "p1": x[None, :, :3]})
    assert not v.separated and any("leaves its tube" in r for r in v.reasons)
    assert v.tube_excess_m > 0.3  # ~0.5 * 0.1 * 4^2 - rho
    # The same trajectory passes when the claimed tube is wide enough.
    assert (
        _verify(one, {**arrays, "u1": u1, "p1": x[None, :, :3]}, rho1=np.array([1.0])).reasons
        == ()
    )


def test_separation_violation_is_caught(solved):
    one, arrays, _, _ = solved
    model = DoubleIntegrator(dt=one.dt)
    # Both UAS keep their plans: in the tubes, within bounds, but in conflict.
    u1, u2 = model.plan_inputs(one.x1), model.plan_inputs(one.x2)
    p1, p2 = model.replay_plan(one.x1)[..., :3], model.replay_plan(one.x2)[..., :3]
    v = _verify(one, {"p1": p1, "p2": p2, "u1": u1, "u2": u2})
    assert not v.separated and len(v.reasons) == 1 and "separation" in v.reasons[0]
    assert v.min_separation_m < one.delta


def test_verify_files_reads_the_shared_formats_and_flags_disagreements(solved, tmp_path):
    _, _, sset, res = solved
    save_scenarios(tmp_path / "s.npz", sset)
    claimed = np.array([r.separated for r in res])
    flipped = claimed.copy()
    flipped[3] = not flipped[3]
    rs = ResultSet(
        p1=np.stack([r.x1[:, :3] for r in res[:8]]), p2=np.stack([r.x2[:, :3] for r in res[:8]]),
        u1=np.stack([r.u1 for r in res[:8]]), u2=np.stack([r.u2 for r in res[:8]]),
        separated=flipped[:8], time_s=np.full(8, 1e-3), rho1=sset.rho1[:8],
        rho2=sset.rho2[:8], u_max=5.9, v_max=2.0, policy="greedy",
    )  # fmt: skip
    save_results(tmp_path / "r.npz", rs)
    report, got = verify_files(tmp_path / "s.npz", tmp_path / "r.npz")
    assert len(report.verdicts) == 8  # a result of 8 cases checks the file's first 8
    np.testing.assert_array_equal(got, flipped[:8])
    np.testing.assert_array_equal(report.disagreements(got), [3])


def test_command_line_reports_disagreements(solved, tmp_path, capsys):
    from l2f_deconflict.verify import main

    _, _, sset, res = solved
    save_scenarios(tmp_path / "s.npz", sset)
    arrays = dict(
        p1=np.stack([r.x1[:, :3] for r in res]),
        p2=np.stack([r.x2[:, :3] for r in res]),
        u1=np.stack([r.u1 for r in res]),
        u2=np.stack([r.u2 for r in res]),
        time_s=np.full(10, 1e-3),
        rho1=sset.rho1,
        rho2=sset.rho2,
        u_max=5.9,
        v_max=2.0,
        policy="greedy",
    )
    honest = np.array([r.separated for r in res])
    save_results(tmp_path / "ok.npz", ResultSet(separated=honest, **arrays))
    assert main([str(tmp_path / "s.npz"), str(tmp_path / "ok.npz")]) == 0
    lie = honest.copy()
    lie[0] = not lie[0]
    save_results(tmp_path / "lie.npz", ResultSet(separated=lie, **arrays))
    assert main([str(tmp_path / "s.npz"), str(tmp_path / "lie.npz")]) == 1
    assert "disagreements 1" in capsys.readouterr().out
    assert main([str(tmp_path / "s.npz")]) == 2
