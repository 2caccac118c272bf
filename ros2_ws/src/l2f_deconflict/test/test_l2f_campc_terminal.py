"""CA-MPC terminal margin: a revision ends inside the tube, moving like the plan."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from l2f_core.model import DoubleIntegrator
from l2f_deconflict.campc import CampcConfig, CampcSolver
from l2f_deconflict.policies import greedy_decisions

_spec = importlib.util.spec_from_file_location(
    "l2f_core_cases", Path(__file__).with_name("l2f_core_cases.py")
)
cases_mod = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cases_mod)

MODEL = DoubleIntegrator()
RHO = 0.1
MARGIN = 0.05


CASES = cases_mod.sampled_cases(per_family=6, rho=RHO, seed=300)
N = CASES[0].n_steps


def _config(kind: str, margin: float) -> CampcConfig:
    if kind == "smooth":  # the shipped CA-MPC: weighted input objective
        return CampcConfig.smooth(terminal_margin=margin)
    return CampcConfig(terminal_margin=margin)


def _solve(margin, case, prty=-1, kind="faithful"):
    solver = CampcSolver(MODEL, N, prty, config=_config(kind, margin))
    d = greedy_decisions(case.z, case.delta)
    return solver.solve(case.x1, MODEL.replay_plan(case.x2), case.rho1, d, case.delta)


def _end_offsets(case, res):
    """(position offset from the tube centre, velocity offset from the plan) at step N."""
    end = res.states[-1]
    return (
        float(np.abs(end[0:3] - case.x1[-1, 0:3]).max()),
        float(np.abs(end[3:6] - case.x1[-1, 3:6]).max()),
    )


def test_zero_margin_is_the_paper_lp_bit_for_bit():
    for c in CASES[:6]:
        a, b = (
            _solve(0.0, c),
            CampcSolver(MODEL, N, -1).solve(
                c.x1, MODEL.replay_plan(c.x2), c.rho1, greedy_decisions(c.z, c.delta), c.delta
            ),
        )
        np.testing.assert_array_equal(a.inputs, b.inputs)
        assert a.slack == b.slack


def _inside(case, res) -> bool:
    pos, vel = _end_offsets(case, res)
    return pos <= RHO - MARGIN + 1e-6 and vel <= MARGIN + 1e-6


@pytest.mark.parametrize("kind", ["faithful", "smooth"])
@pytest.mark.parametrize("prty", [-1, 1])
def test_revisions_end_inside_the_margin_unless_that_costs_separation(prty, kind):
    """With the margin a solution ends ``MARGIN`` inside the tube and within ``MARGIN``
    m/s of the plan's velocity, or it is an answer of the LP without the margin, which
    then leaves less slack: the margin never costs separation; every conflict the LP
    separates without it, it separates with it, ending inside. Without the margin most
    revisions end farther out (the constraint binds)."""
    beyond = separated = 0
    for c in CASES:
        free, tight = _solve(0.0, c, prty, kind), _solve(MARGIN, c, prty, kind)
        assert tight.status.has_solution, (c, tight.status)
        assert tight.tube_violation <= 1e-6
        assert tight.slack <= free.slack + 1e-6  # never less separated
        if free.zero_slack:
            separated += 1
            assert tight.zero_slack and _inside(c, tight)
        elif not _inside(c, tight):  # the LP's optimum without the margin (maybe another vertex)
            assert tight.slack == pytest.approx(free.slack, abs=1e-6)
            assert tight.lp_solves > free.lp_solves
        beyond += not _inside(c, free)
    assert beyond >= len(CASES) // 3
    if prty == -1:  # the low's CA-MPC_1 on greedy decisions separates these cases
        assert separated == len(CASES)


@pytest.mark.parametrize("value", [-0.01, float("nan"), float("inf")])
def test_invalid_terminal_margin_raises_naming_the_field(value):
    with pytest.raises(ValueError, match="terminal_margin"):
        CampcConfig(terminal_margin=value)
