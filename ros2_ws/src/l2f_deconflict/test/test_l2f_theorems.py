"""Theorems 1 and 2 of the paper on sampled conflicts."""

import importlib.util
from pathlib import Path

import numpy as np

from l2f_core.geometry import separation_inf
from l2f_core.model import DoubleIntegrator
from l2f_deconflict.campc import CampcConfig, JointLpSolver
from l2f_deconflict.l2f import CampcPair, ResolutionStatus, final_check, run_algorithm1
from l2f_deconflict.milp import MilpConfig, MilpObjective, solve_milp
from l2f_deconflict.policies import GreedyPolicy, RandomPolicy

_spec = importlib.util.spec_from_file_location(
    "l2f_core_cases", Path(__file__).with_name("l2f_core_cases.py")
)
cases_mod = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cases_mod)

MODEL = DoubleIntegrator()
ZERO_SLACK = (ResolutionStatus.SEPARATED_BY_UAS1, ResolutionStatus.SEPARATED_BY_UAS2)


def test_theorem1_zero_slack_implies_separated_and_in_tubes():
    """Theorem 1: whenever Algorithm 1 ends with a zero-slack CA-MPC (UAS 1 alone, or
    UAS 2 after UAS 1), the re-simulated pair is non-conflicting (|z_k|_inf >= delta,
    exactly) and both stay in their tubes. Checked on 60 sampled cases x 2 policies."""
    cases = cases_mod.sample_cases(7, 30, rho=0.05) + cases_mod.sample_cases(8, 30, rho=0.07)
    solvers = CampcPair(MODEL, CampcConfig())
    seen = {s: 0 for s in ZERO_SLACK}
    for policy in (GreedyPolicy(), RandomPolicy(seed=1)):
        for c in cases:
            out = run_algorithm1(c, policy.decide(c), solvers)
            if out.status not in ZERO_SLACK:
                continue
            seen[out.status] += 1
            chk, x1, x2 = final_check(c, MODEL, out.u1, out.u2)
            assert chk.separated, (out.status, chk)
            assert np.min(separation_inf(x1[:, :3], x2[:, :3])) >= c.delta
            assert chk.tube_excess1 <= 1e-6 and chk.tube_excess2 <= 1e-6
            if out.status is ResolutionStatus.SEPARATED_BY_UAS1:
                # UAS 2 kept its plan: the inputs are exactly the plan's
                np.testing.assert_array_equal(out.u2, MODEL.plan_inputs(c.x2))
    assert seen[ResolutionStatus.SEPARATED_BY_UAS1] >= 5
    assert seen[ResolutionStatus.SEPARATED_BY_UAS2] >= 1


def test_theorem2_milp_feasible_implies_zero_slack_solution():
    """Theorem 2: where the MILP is feasible, its decisions give the CA-MPCs a zero-slack
    solution (Definition 3: CA-MPC_1 zero slack, or CA-MPC_2 zero slack after it), and
    the joint LP for those decisions (the MILP with fixed binaries) has zero slack."""
    cases = cases_mod.sample_cases(12, 18, rho=0.055)
    solvers = CampcPair(MODEL, CampcConfig())
    joint = JointLpSolver(MODEL, 40, config=CampcConfig())
    feasible = 0
    for c in cases:
        r = solve_milp(c, MODEL, config=MilpConfig(objective=MilpObjective.FEASIBILITY))
        if not r.feasible:
            continue
        feasible += 1
        out = run_algorithm1(c, r.decisions, solvers)
        assert out.status in ZERO_SLACK, out.status
        assert joint.solve(c, r.decisions).zero_slack
    assert feasible >= 12
