"""Conflict-resolution policies: greedy on hand-built z, seeded random, MILP fallback."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from l2f_core.geometry import Face
from l2f_core.model import DoubleIntegrator
from l2f_deconflict.case import ConflictCase
from l2f_deconflict.policies import (
    ConflictResolutionPolicy,
    GreedyPolicy,
    MilpPolicy,
    RandomPolicy,
    greedy_decisions,
)
from l2f_deconflict.registry import POLICY_NAMES, make_policy

_spec = importlib.util.spec_from_file_location(
    "l2f_core_cases", Path(__file__).with_name("l2f_core_cases.py")
)
cases_mod = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cases_mod)

MODEL = DoubleIntegrator()


def _case_from_z(z):
    """Case whose planned difference is z (UAS 2 at the origin)."""
    z = np.asarray(z, float)
    x1 = np.zeros((z.shape[0], 6))
    x1[:, :3] = z
    return ConflictCase(x1, np.zeros_like(x1), 0.05, 0.05, 0.1)


def test_greedy_picks_the_face_of_largest_margin():
    z = [
        [0.3, 0.1, -0.2],  # x largest, positive: UAS 1 east -> X_POS
        [-0.3, 0.1, 0.2],  # x largest, negative -> X_NEG
        [0.0, 0.05, 0.0],  # y -> Y_POS
        [0.01, -0.02, 0.015],  # y negative -> Y_NEG
        [0.1, 0.1, 0.4],  # z up -> Z_POS
        [0.0, 0.0, -1e-3],  # z down -> Z_NEG
        [0.0, 0.0, 0.0],  # all tie -> lowest value X_POS
        [-0.2, 0.2, 0.0],  # tie X_NEG / Y_POS -> lowest value X_NEG
    ]
    want = [
        Face.X_POS,
        Face.X_NEG,
        Face.Y_POS,
        Face.Y_NEG,
        Face.Z_POS,
        Face.Z_NEG,
        Face.X_POS,
        Face.X_NEG,
    ]
    d = GreedyPolicy().decide(_case_from_z(z))
    assert d.dtype == np.int64
    assert d.tolist() == [int(f) for f in want]
    # the margin of the chosen face is max over faces of g - H z, i.e. max |z_i| - delta
    assert greedy_decisions(np.array(z), 0.1).tolist() == d.tolist()


def test_random_is_seeded_reproducible_and_valid():
    cases = cases_mod.sample_cases(2, 4)
    a = [RandomPolicy(seed=5).decide(c) for c in cases[:1]]
    b = [RandomPolicy(seed=5).decide(c) for c in cases[:1]]
    np.testing.assert_array_equal(a[0], b[0])
    p, q = RandomPolicy(seed=5), RandomPolicy(seed=5)
    seq_p = np.concatenate([p.decide(c) for c in cases])
    seq_q = np.concatenate([q.decide(c) for c in cases])
    np.testing.assert_array_equal(seq_p, seq_q)
    assert not np.array_equal(seq_p, np.concatenate([RandomPolicy(6).decide(c) for c in cases]))
    big = np.concatenate([p.decide(cases[0]) for _ in range(200)])
    assert big.min() == 0 and big.max() == 5
    # roughly uniform: each face within 20 % of 1/6 over 8200 draws
    freq = np.bincount(big, minlength=6) / big.size
    assert np.all(np.abs(freq - 1 / 6) < 0.2 / 6)


def test_milp_policy_uses_the_milp_and_falls_back_when_infeasible():
    c = cases_mod.sample_cases(4, 1, rho=0.06)[0]
    pol = MilpPolicy(MODEL)
    d = pol.decide(c)
    assert not pol.last_fell_back and pol.last_result.feasible
    np.testing.assert_array_equal(d, pol.last_result.decisions)
    x1 = cases_mod.leg([0, 0, 1], [1, 0, 1])
    x2 = cases_mod.leg([0.05, 0, 1], [-1, 0, 1])
    bad = ConflictCase(x1, x2, 0.05, 0.05)  # conflict at step 0: no MILP solution
    d = pol.decide(bad)
    assert pol.last_fell_back
    np.testing.assert_array_equal(d, GreedyPolicy().decide(bad))


def test_make_policy_and_protocol():
    for name in POLICY_NAMES:
        p = make_policy(name, MODEL, seed=0)
        assert isinstance(p, ConflictResolutionPolicy) and p.name == name
    with pytest.raises(ValueError, match="no-such-policy"):
        make_policy("no-such-policy", MODEL)
    with pytest.raises(ValueError, match="unknown options"):
        make_policy("milp", MODEL, colour="red")
    with pytest.raises(ValueError, match="case"):
        GreedyPolicy().decide(np.zeros((41, 3)))
