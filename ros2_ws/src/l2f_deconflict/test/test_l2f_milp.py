"""Centralised MILP: pruning is exact, tight big-M matches the plain formulation."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from l2f_deconflict.case import ConflictCase
from l2f_deconflict.geometry import face_margins, separation_inf
from l2f_deconflict.l2f import final_check
from l2f_deconflict.milp import MilpConfig, MilpObjective, MilpStatus, prune, solve_milp
from l2f_deconflict.model import DoubleIntegrator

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
