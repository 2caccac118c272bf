"""Centralised MILP: pruning is exact, tight big-M matches the plain formulation."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from l2f_core.geometry import face_margins, separation_inf
from l2f_core.model import DoubleIntegrator
from l2f_deconflict.case import ConflictCase
from l2f_deconflict.l2f import final_check
from l2f_deconflict.milp import MilpConfig, MilpObjective, MilpStatus, prune, solve_milp

_spec = importlib.util.spec_from_file_location(
    "l2f_core_cases", Path(__file__).with_name("l2f_core_cases.py")
)
cases_mod = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cases_mod)

MODEL = DoubleIntegrator()


def test_far_apart_plans_need_no_binary_and_cost_nothing():
    """Plans 1 m apart in z that are exactly ZOH trajectories: every step is proved
    separated by the tube boxes, so no binary and no row; the L1 optimum is the plan (0)."""
    rng = np.random.default_rng(0)
    u1 = rng.uniform(-0.5, 0.5, (40, 3))
    u2 = rng.uniform(-0.5, 0.5, (40, 3))
    x1 = MODEL.simulate(np.array([0, 0, 2.0, 0, 0, 0]), u1)
    x2 = MODEL.simulate(np.array([0, 0, 1.0, 0, 0, 0]), u2)
    case = ConflictCase(x1, x2, 0.05, 0.05)
    pr = prune(case, MODEL)
    assert pr.guaranteed.all() and pr.binary_steps.size == 0
    r = solve_milp(case, MODEL)
    assert r.status is MilpStatus.OPTIMAL
    assert r.n_binaries == 0 and r.objective == pytest.approx(0.0, abs=1e-7)
    np.testing.assert_allclose(r.inputs1, u1, atol=1e-6)


def test_conflict_at_step_zero_is_infeasible_before_solving():
    x1 = cases_mod.leg([0, 0, 1], [1, 0, 1])
    x2 = cases_mod.leg([0.05, 0, 1], [-1, 0, 1])
    case = ConflictCase(x1, x2, 0.2, 0.2)
    assert prune(case, MODEL).infeasible_steps.tolist() == [0]
    r = solve_milp(case, MODEL)
    assert r.status is MilpStatus.INFEASIBLE and not r.feasible
    assert np.all(r.decisions == -1)


def test_head_on_on_one_line_needs_the_two_tubes():
    """Head-on on one line: the UAS must open delta sideways. rho = 0.06 each (0.12 >=
    0.1): feasible; rho = 0.045 each (0.09 < 0.1): infeasible, proved by the pruning."""
    x1 = cases_mod.leg([-1.2, 0, 1], [1.2, 0, 1])
    x2 = cases_mod.leg([1.2, 0, 1], [-1.2, 0, 1])
    ok = solve_milp(ConflictCase(x1, x2, 0.06, 0.06), MODEL)
    assert ok.feasible
    bad = ConflictCase(x1, x2, 0.045, 0.045)
    assert prune(bad, MODEL).infeasible_steps.size > 0
    assert solve_milp(bad, MODEL).status is MilpStatus.INFEASIBLE


@pytest.mark.parametrize("objective", list(MilpObjective))
def test_pruned_tight_big_m_agrees_with_the_plain_formulation(objective):
    """Same feasibility verdict and (for L1) the same optimum as all 6(N+1) binaries with
    M = 100, on sampled cases; the pruned model keeps far fewer binaries."""
    cases = cases_mod.sample_cases(21, 3, rho=0.06)
    if objective is MilpObjective.INPUT_L1:
        cases = cases[:2]  # the plain formulation proves L1 optimality slowly (~2 s each)
    for c in cases:
        a = solve_milp(c, MODEL, config=MilpConfig(objective=objective, mip_rel_gap=1e-6))
        b = solve_milp(
            c, MODEL, config=MilpConfig(objective=objective, mip_rel_gap=1e-6, pruning=False)
        )
        assert a.feasible == b.feasible
        assert b.n_binaries == 6 * (c.n_steps + 1)
        assert a.n_binaries < b.n_binaries / 4
        if a.feasible and objective is MilpObjective.INPUT_L1:
            assert a.objective == pytest.approx(b.objective, rel=1e-4, abs=1e-5)


def test_milp_solutions_pass_the_exact_check_and_decisions_hold():
    for c in cases_mod.sample_cases(4, 6, rho=0.06):
        r = solve_milp(c, MODEL, config=MilpConfig(objective=MilpObjective.FEASIBILITY))
        assert r.feasible
        chk, x1, x2 = final_check(c, MODEL, r.inputs1, r.inputs2)
        assert chk.separated
        np.testing.assert_allclose(x1, r.states1, atol=0)
        # each decision d_k is a face that the MILP's own z_k satisfies
        z = r.states1[:, :3] - r.states2[:, :3]
        m = face_margins(z, c.delta)[np.arange(c.n_steps + 1), r.decisions]
        assert np.all(m >= 0.0)
        assert np.min(separation_inf(r.states1[:, :3], r.states2[:, :3])) >= c.delta


def test_config_validation():
    with pytest.raises(ValueError, match="time_limit"):
        MilpConfig(time_limit=0.0)
    with pytest.raises(ValueError, match="sep_margin"):
        MilpConfig(sep_margin=float("nan"))
    with pytest.raises(ValueError):
        MilpConfig(objective="max_fun")
    with pytest.raises(ValueError, match="case"):
        solve_milp("not a case", MODEL)


def _row_formulation_l1_optimum(case: ConflictCase, model: DoubleIntegrator) -> float:
    """Independent reference: the L1 MILP written the textbook way with scipy's
    ``milp`` (dense matrices, explicit ``t >= |u - u_plan|`` rows, every state and
    input a column, the pruned binaries and big-M of :func:`prune`)."""
    from scipy.optimize import Bounds, LinearConstraint, milp

    n, dt = case.n_steps, model.dt
    pr = prune(case, model)
    nx, nu = 6 * (n + 1), 3 * n
    w = nx + nu  # per UAS: [x, u]
    bin_kf = [(k, i) for k in pr.binary_steps for i in range(6) if pr.possible[k, i]]
    nb = len(bin_kf)
    ncol = 2 * w + 2 * nu + nb  # [x1, u1, x2, u2, t1, t2, b]
    rows, lo, hi = [], [], []

    def row():
        return np.zeros(ncol)

    for j in range(2):
        for k in range(n):
            for a in range(3):
                # p_{k+1} = p_k + dt v_k + dt^2/2 u_k ; v_{k+1} = v_k + dt u_k
                r = row()
                r[j * w + 6 * (k + 1) + a] = 1.0
                r[j * w + 6 * k + a] = -1.0
                r[j * w + 6 * k + 3 + a] = -dt
                r[j * w + nx + 3 * k + a] = -0.5 * dt * dt
                rows.append(r), lo.append(0.0), hi.append(0.0)
                r = row()
                r[j * w + 6 * (k + 1) + 3 + a] = 1.0
                r[j * w + 6 * k + 3 + a] = -1.0
                r[j * w + nx + 3 * k + a] = -dt
                rows.append(r), lo.append(0.0), hi.append(0.0)
    normals = np.repeat(np.eye(3), 2, axis=0) * np.tile([1.0, -1.0], 3)[:, None]  # +x, -x, ..
    g = -case.delta - 1e-5

    def sep(k, i):
        r = row()
        r[6 * k : 6 * k + 3] = -normals[i]  # face i: n_i . z >= delta <=> -n_i . z <= g
        r[w + 6 * k : w + 6 * k + 3] = normals[i]
        return r

    for k in pr.forced_steps:
        i = int(np.argmax(pr.possible[k]))
        rows.append(sep(k, i)), lo.append(-np.inf), hi.append(g)
    for b, (k, i) in enumerate(bin_kf):
        r = sep(k, i)
        r[2 * w + 2 * nu + b] = pr.big_m[k, i]
        rows.append(r), lo.append(-np.inf), hi.append(g + pr.big_m[k, i])
    for k in pr.binary_steps:
        r = row()
        for b, (kk, _) in enumerate(bin_kf):
            if kk == k:
                r[2 * w + 2 * nu + b] = 1.0
        rows.append(r), lo.append(1.0), hi.append(np.inf)
    for j, xp in enumerate((case.x1, case.x2)):
        up = model.plan_inputs(xp).ravel()
        for c in range(nu):
            for s in (1.0, -1.0):  # t - s (u - u_plan) >= 0
                r = row()
                r[2 * w + j * nu + c] = 1.0
                r[j * w + nx + c] = -s
                rows.append(r), lo.append(-s * up[c]), hi.append(np.inf)
    col_lo, col_hi = np.full(ncol, -np.inf), np.full(ncol, np.inf)
    for j, (xp, rho) in enumerate(((case.x1, case.rho1), (case.x2, case.rho2))):
        from l2f_deconflict.campc import state_bounds

        slo, shi = state_bounds(model, xp, rho, 1e-6)
        col_lo[j * w : j * w + nx], col_hi[j * w : j * w + nx] = slo, shi
        col_lo[j * w + nx : (j + 1) * w] = -np.tile(model.u_max, n)
        col_hi[j * w + nx : (j + 1) * w] = np.tile(model.u_max, n)
    col_lo[2 * w :] = 0.0
    col_hi[2 * w + 2 * nu :] = 1.0
    cost = np.zeros(ncol)
    cost[2 * w : 2 * w + 2 * nu] = 1.0
    integrality = np.zeros(ncol)
    integrality[2 * w + 2 * nu :] = 1
    res = milp(
        cost,
        constraints=LinearConstraint(np.array(rows), lo, hi),
        bounds=Bounds(col_lo, col_hi),
        integrality=integrality,
        options={"mip_rel_gap": 1e-7},
    )
    assert res.success, res.message
    return float(res.fun)


def test_split_input_l1_has_the_optimum_of_the_textbook_row_formulation():
    """The INPUT_L1 model (inputs split around the plan's, no |.| rows) reaches the same
    optimum as an independent dense scipy model with explicit t >= |u - u_plan| rows, and
    its reported objective is the L1 deviation of the inputs it returns; the lean HiGHS
    search and the default search agree."""
    from l2f_deconflict.scenarios import generate

    s = generate("hard_inline", 2, 5)
    cases = [ConflictCase(s.x1[i], s.x2[i], 0.055, 0.055, s.delta, s.dt) for i in range(2)]
    cases += cases_mod.sample_cases(8, 1, rho=0.06)
    for c in cases:
        cfg = MilpConfig(mip_rel_gap=1e-7)
        a = solve_milp(c, MODEL, config=cfg)
        assert a.status is MilpStatus.OPTIMAL
        ref = _row_formulation_l1_optimum(c, MODEL)
        assert ref > 1e-3  # a real manoeuvre, not the trivial 0
        assert a.objective == pytest.approx(ref, rel=1e-5, abs=1e-7)
        dev = np.abs(a.inputs1 - MODEL.plan_inputs(c.x1)).sum()
        dev += np.abs(a.inputs2 - MODEL.plan_inputs(c.x2)).sum()
        assert dev == pytest.approx(a.objective, rel=1e-6, abs=1e-8)
        b = solve_milp(c, MODEL, config=MilpConfig(mip_rel_gap=1e-7, lean_search=False))
        assert b.objective == pytest.approx(a.objective, rel=1e-5, abs=1e-7)
