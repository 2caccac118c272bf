"""Pipelines: every Resolution is self-consistent; improved vs faithful; the registry."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from l2f_core.model import DoubleIntegrator
from l2f_deconflict import registry
from l2f_deconflict.case import ConflictCase
from l2f_deconflict.l2f import L2fPipeline, Resolution, ResolutionStatus
from l2f_deconflict.policies import GreedyPolicy
from l2f_deconflict.registry import PIPELINE_NAMES, make_pipeline, register_pipeline

_spec = importlib.util.spec_from_file_location(
    "l2f_core_cases", Path(__file__).with_name("l2f_core_cases.py")
)
cases_mod = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cases_mod)

MODEL = DoubleIntegrator()


def _head_on_line(rho, half_length=1.2):
    a = half_length
    x1 = cases_mod.leg([-a, 0, 1], [a, 0, 1])
    x2 = cases_mod.leg([a, 0, 1], [-a, 0, 1])
    return ConflictCase(x1, x2, rho, rho, 0.1)


def _step0_conflict():
    x1 = cases_mod.leg([0, 0, 1], [1, 0, 1])
    x2 = cases_mod.leg([0.05, 0, 1], [-1, 0, 1])
    return ConflictCase(x1, x2, 0.05, 0.05)


def _independent_verdict(case, r):
    """Separation, tubes and bounds recomputed here from u1, u2 alone."""
    dt = case.dt
    ok = True
    for x_plan, u, rho in ((case.x1, r.u1, case.rho1), (case.x2, r.u2, case.rho2)):
        p, v = x_plan[0, :3].copy(), x_plan[0, 3:].copy()
        ps, vs = [p.copy()], [v.copy()]
        for k in range(case.n_steps):
            p = p + dt * v + 0.5 * dt**2 * u[k]
            v = v + dt * u[k]
            ps.append(p.copy())
            vs.append(v.copy())
        ps, vs = np.array(ps), np.array(vs)
        ok &= np.max(np.abs(ps - x_plan[:, :3])) <= rho + 1e-6
        ok &= np.max(np.abs(u)) <= MODEL.u_max[0] + 1e-6
        ok &= np.max(np.abs(vs)) <= MODEL.v_max[0] + 1e-6
        if x_plan is case.x1:
            p1 = ps
        else:
            p2 = ps
    ok &= np.min(np.max(np.abs(p1 - p2), axis=1)) >= case.delta
    return bool(ok), p1, p2


@pytest.mark.parametrize("name", PIPELINE_NAMES)
def test_every_resolution_is_consistent(name):
    cases = cases_mod.sample_cases(31, 3, rho=0.05) + [_head_on_line(0.06), _step0_conflict()]
    pipe = make_pipeline(name, MODEL, seed=3)
    assert pipe.name == name
    for c in cases:
        r = pipe.resolve(c)
        assert isinstance(r, Resolution) and r.policy == name
        n = c.n_steps
        assert r.decisions.shape == (n + 1,) and r.decisions.dtype.kind == "i"
        assert r.decisions.min() >= 0 and r.decisions.max() <= 5
        assert r.u1.shape == (n, 3) and r.u2.shape == (n, 3)
        # x1, x2 are exactly the re-simulation of the applied inputs
        np.testing.assert_array_equal(r.x1, MODEL.simulate(c.x1[0], r.u1))
        np.testing.assert_array_equal(r.x2, MODEL.simulate(c.x2[0], r.u2))
        verdict, p1, p2 = _independent_verdict(c, r)
        np.testing.assert_allclose(p1, r.x1[:, :3], atol=1e-9)
        assert r.separated == verdict
        assert r.time_s > 0.0
        if r.status is ResolutionStatus.SEPARATED_BY_UAS1:
            np.testing.assert_array_equal(r.u2, MODEL.plan_inputs(c.x2))
            assert r.slack2 == 0.0
        if r.status in (ResolutionStatus.SEPARATED_BY_UAS1, ResolutionStatus.SEPARATED_BY_UAS2):
            assert r.separated
        with pytest.raises(ValueError):
            r.u1[0, 0] = 1.0  # read-only arrays
    # the step-0 conflict can never be separated
    last = pipe.resolve(cases[-1])
    assert not last.separated
    if name == "milp":  # the MILP is infeasible there: greedy fallback, and it says so
        assert any("fallback" in n for n in last.notes)
        np.testing.assert_array_equal(last.decisions, GreedyPolicy().decide(cases[-1]))


def test_improved_pipeline_never_loses_and_wins_on_a_face_flip():
    """greedy-plus starts from greedy's Algorithm 1, so it separates whatever greedy does.
    On a slow head-on conflict on one line (0.6 m legs) greedy flips X_NEG -> X_POS at
    the crossing, which no trajectory in a thin tube can follow at that speed, and fails;
    a constant Y face over the conflict window through the joint LP separates. (On fast
    2.4 m legs greedy's flip succeeds: the UAS swap x-order between two samples, which
    the discrete-time Definition 1 allows.)"""
    greedy = make_pipeline("greedy", MODEL)
    plus = make_pipeline("greedy-plus", MODEL)
    seq = make_pipeline("greedy-plus-seq", MODEL)
    for c in cases_mod.sample_cases(17, 8, rho=0.05):
        g = greedy.resolve(c).separated
        assert plus.resolve(c).separated >= g and seq.resolve(c).separated >= g
    c = _head_on_line(0.06, half_length=0.3)
    g, p, q = greedy.resolve(c), plus.resolve(c), seq.resolve(c)
    assert not g.separated and p.separated and q.separated
    assert p.status is ResolutionStatus.SEPARATED_JOINTLY
    assert any("repair" in n or "bridge" in n or "window" in n for n in q.notes)


def test_milp_central_matches_the_milp():
    c = cases_mod.sample_cases(9, 1, rho=0.06)[0]
    r = make_pipeline("milp-central", MODEL).resolve(c)
    assert r.separated and r.status is ResolutionStatus.SEPARATED_JOINTLY
    inf = make_pipeline("milp-central", MODEL).resolve(_step0_conflict())
    assert inf.status is ResolutionStatus.NOT_SEPARATED
    np.testing.assert_array_equal(inf.u1, MODEL.plan_inputs(_step0_conflict().x1))


def test_registry_and_factory_errors():
    with pytest.raises(ValueError, match="no-such-pipeline"):
        make_pipeline("no-such-pipeline", MODEL)
    with pytest.raises(ValueError, match="unknown options"):
        make_pipeline("greedy", MODEL, colour="red")
    with pytest.raises(ValueError, match="backend"):
        make_pipeline("greedy", MODEL, backend="cplex")
    with pytest.raises(ValueError, match="model"):
        make_pipeline("greedy", "model")
    with pytest.raises(ValueError, match="already registered"):
        register_pipeline("greedy", lambda model, **kw: None)

    def factory(model, *, seed=None, **options):
        return L2fPipeline("test-greedy-copy", GreedyPolicy(), model)

    register_pipeline("test-greedy-copy", factory)
    try:
        assert "test-greedy-copy" in registry.PIPELINE_NAMES
        r = make_pipeline("test-greedy-copy", MODEL).resolve(_head_on_line(0.06))
        assert r.policy == "test-greedy-copy"
    finally:
        registry._REGISTRY.pop("test-greedy-copy")
        registry.PIPELINE_NAMES = tuple(registry._REGISTRY)


def test_bad_cases_raise_value_error_naming_the_field():
    x = cases_mod.leg([0, 0, 1], [1, 0, 1])
    bad = x.copy()
    bad[2, 0] = np.nan
    with pytest.raises(ValueError, match="x1"):
        ConflictCase(bad, x, 0.05, 0.05)
    with pytest.raises(ValueError, match="x2"):
        ConflictCase(x, x[:, :3], 0.05, 0.05)
    with pytest.raises(ValueError, match="rho1"):
        ConflictCase(x, x, -0.05, 0.05)
    with pytest.raises(ValueError, match="delta"):
        ConflictCase(x, x, 0.05, 0.05, delta=0.0)
    pipe = make_pipeline("greedy", MODEL)
    with pytest.raises(ValueError, match="case"):
        pipe.resolve({"x1": x})
    with pytest.raises(ValueError, match="dt"):
        pipe.resolve(ConflictCase(x, x, 0.05, 0.05, dt=0.05))


def test_bridge_and_repair_rewrite_a_face_flip():
    """A flip X_NEG -> X_POS between steps 2 and 3, with UAS 1 north of UAS 2 (z_y > 0):
    the best bridge holds Y_POS around the flip; a repair at a step with slack takes the
    best other possible face of the attempt's z."""
    from l2f_core.geometry import Face
    from l2f_deconflict.pipelines import bridge_candidates, repair_decisions

    z = np.zeros((6, 3))
    z[:, 0] = [-0.3, -0.2, -0.05, 0.05, 0.2, 0.3]
    z[:, 1] = 0.04
    x1 = np.zeros((6, 6))
    x1[:, :3] = z
    case = ConflictCase(x1, np.zeros((6, 6)), 0.05, 0.05)
    d = np.array([1, 1, 1, 0, 0, 0])
    possible = np.ones((6, 6), dtype=bool)
    cands = dict(bridge_candidates(case, d, possible))
    np.testing.assert_array_equal(cands["bridge w=1 r=0"], [1, 1, 2, 2, 0, 0])
    np.testing.assert_array_equal(cands["bridge w=2 r=0"], [1, 2, 2, 2, 2, 0])
    assert cands["bridge w=1 r=1"][2] == Face.Z_POS  # ties in z: the lower Face value
    lam = np.array([0, 0, 0.05, 0.05, 0, 0.0])
    possible[3, Face.Y_POS] = False
    rep = repair_decisions(case, d, z, lam, possible)
    # step 2: X_NEG -> Y_POS; step 3: X_POS is excluded, Y_POS not allowed; margins are
    # X_NEG -0.15, Y_NEG -0.14, Z_POS = Z_NEG -0.1 -> Z_POS (lower Face value)
    assert rep.tolist() == [1, 1, 2, 4, 0, 0]
