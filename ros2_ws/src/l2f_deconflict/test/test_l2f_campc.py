"""CA-MPC (eq. campc): OSQP vs HiGHS, exact re-simulation, an analytic slack pattern."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from l2f_core.geometry import Face, separation_inf
from l2f_core.model import DoubleIntegrator
from l2f_deconflict.campc import (
    CampcConfig,
    CampcSolver,
    CampcStatus,
    JointLpSolver,
    LpBackend,
    check_decisions,
)
from l2f_deconflict.policies import greedy_decisions

_spec = importlib.util.spec_from_file_location(
    "l2f_core_cases", Path(__file__).with_name("l2f_core_cases.py")
)
cases_mod = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cases_mod)

MODEL = DoubleIntegrator()
N = 40


def _solvers(prty, **kw):
    osqp_cfg = CampcConfig(backend=LpBackend.OSQP, osqp_fallback=False, **kw)
    highs_cfg = CampcConfig(backend=LpBackend.HIGHS, **kw)
    return CampcSolver(MODEL, N, prty, config=osqp_cfg), CampcSolver(
        MODEL, N, prty, config=highs_cfg
    )


def test_osqp_and_highs_agree_on_the_optimal_objective():
    """On sampled cases with greedy decisions and with perturbed greedy ones, both LP
    backends reach the same optimal slack sum, |OSQP - HiGHS| <= 1e-4 m, wherever OSQP
    converges (ADMM often hits its iteration limit on perturbed decisions; the pipelines
    then fall back to HiGHS)."""
    rng = np.random.default_rng(3)
    cases = cases_mod.sample_cases(11, 8, rho=0.05)
    for prty in (-1, +1):
        so, sh = _solvers(prty)
        solved = 0
        for i, c in enumerate(cases * 2):
            d = greedy_decisions(c.z, c.delta)
            if i >= len(cases):
                flip = rng.random(d.size) < 0.1
                d[flip] = rng.integers(0, 6, flip.sum())
            xp, xa = (
                (c.x1, MODEL.replay_plan(c.x2)) if prty < 0 else (c.x2, MODEL.replay_plan(c.x1))
            )
            rh = sh.solve(xp, xa, c.rho1, d, c.delta)
            ro = so.solve(xp, xa, c.rho1, d, c.delta)
            assert rh.status is CampcStatus.OPTIMAL
            if ro.status is CampcStatus.OPTIMAL:
                solved += 1
                assert abs(ro.lp_objective - rh.lp_objective) <= 1e-4
                # the exact slacks of both solutions agree too
                assert abs(ro.slack - rh.slack) <= 1e-4
        assert solved >= len(cases) // 2


def test_solution_is_resimulated_exactly_and_inside_the_tube():
    c = cases_mod.sample_cases(5, 1, rho=0.05)[0]
    d = greedy_decisions(c.z, c.delta)
    for backend in LpBackend:
        s = CampcSolver(MODEL, N, -1, config=CampcConfig(backend=backend))
        r = s.solve(c.x1, MODEL.replay_plan(c.x2), c.rho1, d, c.delta)
        assert r.status.has_solution
        np.testing.assert_allclose(r.states, MODEL.simulate(c.x1[0], r.inputs), atol=0, rtol=0)
        np.testing.assert_array_equal(r.states[0], c.x1[0])
        assert np.max(np.abs(r.states[:, :3] - c.x1[:, :3])) <= c.rho1 + 1e-6
        assert np.max(np.abs(r.inputs)) <= MODEL.u_max[0]
        assert np.max(np.abs(r.states[:, 3:])) <= MODEL.v_max[0] + 1e-6
        # the reported slacks are the exact per-step shortfalls of the flown trajectory
        z = MODEL.replay_plan(c.x2)[:, :3] - r.states[:, :3]
        h = np.array([[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1.0]])
        lam = np.maximum(0.0, -1 * np.einsum("ki,ki->k", h[d], z) - (-c.delta))
        np.testing.assert_allclose(r.lambdas, lam, atol=1e-12)


@pytest.mark.parametrize("backend", list(LpBackend))
def test_head_on_on_the_same_line_has_the_analytic_slack_pattern(backend):
    """Head-on along x on one line, face Y_POS at every step, rho = 0.02 < delta:
    UAS 1 alone can shift at most rho north, so lambda_0 = delta (step 0 is fixed),
    lambda_k >= delta - rho everywhere, with equality once it has had time to get there."""
    x1 = cases_mod.leg([-1.2, 0, 1], [1.2, 0, 1])
    x2 = cases_mod.leg([1.2, 0, 1], [-1.2, 0, 1])
    rho, delta = 0.02, 0.1
    d = np.full(N + 1, int(Face.Y_POS))
    s = CampcSolver(MODEL, N, -1, config=CampcConfig(backend=backend))
    r = s.solve(x1, MODEL.replay_plan(x2), rho, d, delta)
    assert r.status is CampcStatus.OPTIMAL
    assert r.lambdas[0] == pytest.approx(delta, abs=1e-12)
    assert np.all(r.lambdas >= delta - rho - 1e-9)
    np.testing.assert_allclose(r.lambdas[5:], delta - rho + CampcConfig().feas_margin, atol=1e-7)
    assert not r.zero_slack


def test_joint_lp_separates_where_one_uas_cannot():
    """Head-on on one line, rho = 0.06 each, faces X_NEG / Y_POS / X_POS (Y_POS where
    |planned z_x| < 0.3 m): UAS 1 alone can open at most 0.06 < 0.1 m sideways, so
    CA-MPC_1 keeps a slack; both together can open 0.12 >= 0.1 m, so the joint LP
    reaches zero slack and the exact separation."""
    from l2f_deconflict.case import ConflictCase

    x1 = cases_mod.leg([-1.2, 0, 1], [1.2, 0, 1])
    x2 = cases_mod.leg([1.2, 0, 1], [-1.2, 0, 1])
    case = ConflictCase(x1, x2, 0.06, 0.06, 0.1)
    zx = case.z[:, 0]
    d = np.where(
        zx <= -0.3, int(Face.X_NEG), np.where(zx >= 0.3, int(Face.X_POS), int(Face.Y_POS))
    )
    assert np.sum(d == Face.Y_POS) >= 2
    one = CampcSolver(MODEL, N, -1, config=CampcConfig(backend=LpBackend.HIGHS))
    r1 = one.solve(case.x1, MODEL.replay_plan(case.x2), case.rho1, d, case.delta)
    assert r1.status is CampcStatus.OPTIMAL and not r1.zero_slack
    # the shortfall at the window steps is delta - rho1 each, exactly (the LP's tube is
    # shrunk by feas_margin = 1 um against round-off)
    expected = 0.1 - (0.06 - CampcConfig().feas_margin)
    np.testing.assert_allclose(r1.lambdas[d == Face.Y_POS], expected, atol=1e-9)
    for backend in LpBackend:
        j = JointLpSolver(MODEL, N, config=CampcConfig(backend=backend)).solve(case, d)
        assert j.zero_slack
        assert np.min(separation_inf(j.states1[:, :3], j.states2[:, :3])) >= case.delta


def test_invalid_inputs_raise_value_error_naming_the_field():
    c = cases_mod.sample_cases(1, 1)[0]
    s = CampcSolver(MODEL, N, -1, config=CampcConfig(backend=LpBackend.HIGHS))
    d = greedy_decisions(c.z, c.delta)
    xa = MODEL.replay_plan(c.x2)
    with pytest.raises(ValueError, match="x_plan"):
        s.solve(c.x1[:-1], xa, 0.05, d)
    bad = c.x1.copy()
    bad[3, 2] = np.nan
    with pytest.raises(ValueError, match="x_plan"):
        s.solve(bad, xa, 0.05, d)
    with pytest.raises(ValueError, match="x_avoid"):
        s.solve(c.x1, xa[:, :2], 0.05, d)
    with pytest.raises(ValueError, match="rho"):
        s.solve(c.x1, xa, -0.1, d)
    with pytest.raises(ValueError, match="decisions"):
        s.solve(c.x1, xa, 0.05, d[:-1])
    with pytest.raises(ValueError, match="decisions"):
        s.solve(c.x1, xa, 0.05, np.full(N + 1, 6))
    with pytest.raises(ValueError, match="decisions"):
        check_decisions(np.full(N + 1, 0.5), N)
    with pytest.raises(ValueError, match="prty"):
        CampcSolver(MODEL, N, 0)
    with pytest.raises(ValueError, match="sep_margin"):
        CampcConfig(sep_margin=-1.0)
    with pytest.raises(ValueError):
        CampcConfig(backend="cplex")


def test_explicit_polyhedral_faces_match_the_cube_and_generalise():
    """faces=SeparationFaces.cube(delta) gives the default result; a 10-face polytope
    (octagon in xy, two z faces) is honoured: zero slack means every chosen face holds."""
    from l2f_core.geometry import SeparationFaces

    c = cases_mod.sample_cases(6, 1, rho=0.06)[0]
    d = greedy_decisions(c.z, c.delta)
    xa = MODEL.replay_plan(c.x2)
    cfg = CampcConfig(backend=LpBackend.HIGHS)
    ref = CampcSolver(MODEL, N, -1, config=cfg).solve(c.x1, xa, c.rho1, d, c.delta)
    cube = SeparationFaces.cube(c.delta)
    alt = CampcSolver(MODEL, N, -1, faces=cube, config=cfg).solve(c.x1, xa, c.rho1, d)
    assert alt.lp_objective == pytest.approx(ref.lp_objective, abs=1e-9)
    ang = np.arange(8) * np.pi / 4
    normals = np.vstack([-np.c_[np.cos(ang), np.sin(ang), np.zeros(8)], [[0, 0, -1], [0, 0, 1]]])
    octo = SeparationFaces(normals, np.full(10, -c.delta))
    marg = octo.margins(c.z)
    d8 = np.argmax(marg, axis=1)
    r = CampcSolver(MODEL, N, -1, faces=octo, config=cfg).solve(c.x1, xa, c.rho1, d8)
    assert r.status is CampcStatus.OPTIMAL
    # UAS 1 (prty -1): -H (x_avoid - x') <= g + lambda, i.e. H z <= g + lambda, z = p1 - p2
    z = r.states[:, :3] - xa[:, :3]
    lam = np.maximum(0.0, np.einsum("ki,ki->k", normals[d8], z) - octo.offsets[d8])
    np.testing.assert_allclose(r.lambdas, lam, atol=1e-12)
    assert r.zero_slack  # 0.06 m tubes leave room for the octagon's faces here
    assert np.all(octo.margins(z)[np.arange(N + 1), d8] >= 0.0)


def test_highs_time_limit_is_per_solve_not_cumulative():
    """HiGHS counts its time limit over the instance's whole life; a persistent CA-MPC
    must re-arm it, or every solve after the first time_limit seconds of solving fails."""
    cases = cases_mod.sample_cases(2, 10, rho=0.05)
    rng = np.random.default_rng(0)
    s = CampcSolver(
        MODEL, N, -1, config=CampcConfig(backend=LpBackend.HIGHS, highs_time_limit=0.01)
    )
    for i in range(60):
        c = cases[i % len(cases)]
        d = rng.integers(0, 6, N + 1)  # random decisions: many simplex iterations
        r = s.solve(c.x1, MODEL.replay_plan(c.x2), c.rho1, d, c.delta)
        assert r.status is CampcStatus.OPTIMAL, i
    assert s._lp._h.getRunTime() > 0.01  # the cumulative clock did pass the limit


def test_a_persistent_solver_answers_as_a_fresh_one_on_every_solve():
    """The persistent LP passes HiGHS only the bounds that changed since its last solve:
    over a sequence of cases, decisions, tubes and further trajectories (rows bounded,
    then unbounded again), each answer has the objective of a solver built for it alone."""
    cases = cases_mod.sample_cases(4, 6, rho=0.05)
    rng = np.random.default_rng(1)
    cfg = CampcConfig(backend=LpBackend.HIGHS)
    kept = CampcSolver(MODEL, N, -1, config=cfg, n_others=2)
    for i in range(24):
        c = cases[i % len(cases)]
        d = greedy_decisions(c.z, c.delta)
        if i % 3 == 1:
            d = rng.integers(0, 6, N + 1)
        others = [(MODEL.replay_plan(cases[(i + 1) % len(cases)].x2), d)][: i % 2]
        rho = c.rho1 * (1.0 + 0.5 * (i % 4))
        args = (c.x1, MODEL.replay_plan(c.x2), rho, d, c.delta)
        r = kept.solve(*args, others=others)
        fresh = CampcSolver(MODEL, N, -1, config=cfg, n_others=2).solve(*args, others=others)
        assert r.status is fresh.status is CampcStatus.OPTIMAL, i
        assert abs(r.lp_objective - fresh.lp_objective) <= 1e-7, i


def test_the_lp_solves_after_a_default_highs_started_the_task_scheduler():
    """The CA-MPC runs HiGHS with threads 1; HiGHS refuses that once a HiGHS with the
    default count (as the MILP runs) has started the process' scheduler. The LP must then
    still solve, with the scheduler it finds."""
    highspy = pytest.importorskip("highspy")
    highspy.Highs.resetGlobalScheduler(True)
    other = highspy.Highs()
    other.setOptionValue("output_flag", False)
    other.addVars(2, np.zeros(2), np.ones(2))
    other.run()
    c = cases_mod.sample_cases(7, 1, rho=0.05)[0]
    s = CampcSolver(MODEL, N, -1, config=CampcConfig(backend=LpBackend.HIGHS))
    r = s.solve(c.x1, MODEL.replay_plan(c.x2), c.rho1, greedy_decisions(c.z, c.delta), c.delta)
    assert r.status is CampcStatus.OPTIMAL
    highspy.Highs.resetGlobalScheduler(True)
