"""CA-MPC with a secondary input objective: same slack optimum, far smoother inputs."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

from l2f_core.geometry import SeparationFaces, segment_excursion
from l2f_core.model import DoubleIntegrator
from l2f_deconflict.campc import (
    SMOOTH_INPUT_WEIGHT,
    CampcConfig,
    CampcSolver,
    CampcStatus,
    SmoothMethod,
)
from l2f_deconflict.policies import greedy_decisions
from l2f_deconflict.registry import make_pipeline

_spec = importlib.util.spec_from_file_location(
    "l2f_core_cases", Path(__file__).with_name("l2f_core_cases.py")
)
cases_mod = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cases_mod)

MODEL = DoubleIntegrator()
U_MAX = float(MODEL.u_max[0])


CASES = cases_mod.sampled_cases(per_family=5, rho=0.05, seed=100)
N = CASES[0].n_steps


def _problems(seed=5):
    """(case, decisions) pairs: greedy ones, and greedy ones with 15 % of the steps
    changed at random (these demand slack, which exercises the lexicographic phase)."""
    rng = np.random.default_rng(seed)
    out = []
    for c in CASES:
        d = greedy_decisions(c.z, c.delta)
        out.append((c, d))
        dp = d.copy()
        flip = rng.random(d.size) < 0.15
        dp[flip] = rng.integers(0, 6, flip.sum())
        out.append((c, dp))
    return out


def _max_step(u):
    return float(np.max(np.abs(np.diff(u, axis=0))))


def test_zero_weights_are_the_faithful_lp_bit_for_bit():
    """Weights 0 (the default) build no second LP: the inputs are those of the paper's
    LP, bit for bit, whatever the other new fields say."""
    assert not CampcConfig().has_input_objective
    a = CampcSolver(MODEL, N, -1)
    b = CampcSolver(MODEL, N, -1, config=CampcConfig(smooth_method="lexicographic", lex_tol=1))
    for c, d in _problems()[:8]:
        xa = MODEL.replay_plan(c.x2)
        ra, rb = a.solve(c.x1, xa, c.rho1, d, c.delta), b.solve(c.x1, xa, c.rho1, d, c.delta)
        np.testing.assert_array_equal(ra.inputs, rb.inputs)
        assert ra.slack == rb.slack and rb.lp_solves == 1 and not rb.smoothed


@pytest.mark.parametrize("method", list(SmoothMethod))
@pytest.mark.parametrize("weights", [(SMOOTH_INPUT_WEIGHT, 0.0), (1e-4, 1e-4), (1e-2, 0.0)])
def test_smooth_keeps_the_slack_optimum_and_removes_the_chatter(method, weights):
    """On sampled cases, for both UAS priorities, persistent (warm) solvers:

    * the smooth CA-MPC reaches the faithful LP's slack optimum within lex_tol (weights
      leaking into the slack would break this on the cases that demand slack);
    * hence the same zero-slack verdict (Algorithm 1's branch) wherever the optimum lies
      outside [sep_margin, (N+1) sep_margin]: the exact slack of an LP-optimal point is
      ``sum_k max(0, lambda_k - sep_margin)``, which differs between optimal vertices (of
      the faithful LP too) by up to sep_margin per step with slack, inside that band;
    * its trajectory is the exact re-simulation of its inputs, inside tube and bounds;
    * wherever the faithful inputs chatter (a step of more than u_max between two
      samples) and the solve was smoothed (all but a few cases in that band), its
      total variation is strictly lower."""
    cfg = CampcConfig(input_weight=weights[0], input_rate_weight=weights[1], smooth_method=method)
    margin = cfg.sep_margin
    chatter = demanding = smoothed = total = leaked = 0
    for prty in (-1, +1):
        faithful = CampcSolver(MODEL, N, prty)
        smooth = CampcSolver(MODEL, N, prty, config=cfg)
        for c, d in _problems():
            xp, xa = (c.x1, c.x2) if prty < 0 else (c.x2, c.x1)
            xa = MODEL.replay_plan(xa)
            rf = faithful.solve(xp, xa, c.rho1, d, c.delta)
            rs = smooth.solve(xp, xa, c.rho1, d, c.delta)
            total += 1
            assert rf.status is CampcStatus.OPTIMAL and rs.status is CampcStatus.OPTIMAL
            assert abs(rs.lp_objective - rf.lp_objective) <= cfg.lex_tol
            steps = max(np.count_nonzero(rf.lambdas), np.count_nonzero(rs.lambdas))
            assert abs(rs.slack - rf.slack) <= cfg.lex_tol + margin * steps
            if not margin <= rf.lp_objective <= (N + 1) * margin:
                assert rs.zero_slack == rf.zero_slack
            demanding += not rf.zero_slack
            np.testing.assert_array_equal(rs.states, MODEL.simulate(xp[0], rs.inputs))
            assert np.max(np.abs(rs.states[:, :3] - xp[:, :3])) <= c.rho1 + 1e-6
            assert np.max(np.abs(rs.inputs)) <= U_MAX
            assert np.max(np.abs(rs.states[:, 3:])) <= MODEL.v_max[0] + 1e-6
            assert rs.input_variation == pytest.approx(np.abs(np.diff(rs.inputs, axis=0)).sum())
            smoothed += rs.smoothed
            if _max_step(rf.inputs) > U_MAX and rs.smoothed:
                chatter += 1
                assert rs.input_variation < rf.input_variation
            if method is SmoothMethod.LEXICOGRAPHIC:
                assert rs.lp_solves == 2
            elif rs.zero_slack and rs.smoothed:
                assert rs.lp_solves == 1
            else:
                assert rs.lp_solves in (2, 3)
                leaked += rs.lp_solves == 3
    assert smoothed >= 0.95 * total
    assert chatter >= 0.9 * total  # the faithful LP chatters almost always: not vacuous
    assert demanding >= 10  # and the slack-demanding branch was exercised
    if method is SmoothMethod.WEIGHTED and weights[0] >= 1e-2:
        # At w_u = 1e-2 the weighted LP alone gives up slack for smoother inputs on some
        # of these: the verification keeps the optimum, and the slack assertions above
        # would catch a weighted-only solve.
        assert leaked >= 1


def _independent_lexicographic(c, d, prty, cfg, x_plan, x_avoid):
    """Condensed LPs (positions as affine maps of u), solved by scipy's linprog: the
    slack optimum, then the input terms with sum lambda <= optimum + lex_tol."""
    n, dt = c.n_steps, MODEL.dt
    k = np.arange(n + 1)[:, None]
    j = np.arange(n)[None, :]
    pos = np.where(j < k, dt**2 * (k - j - 0.5), 0.0)  # (N+1, N) p_k from u_j, one axis
    vel = np.where(j < k, dt, 0.0)
    x0 = x_plan[0]
    p_free = x0[:3] + (k * dt) * x0[3:]
    nu, nl = 3 * n, n + 1
    u_plan = MODEL.plan_inputs(x_plan)
    hd = SeparationFaces.cube(1.0).normals[d]  # (N+1, 3)
    nr = 3 * (n - 1) if cfg.input_rate_weight > 0 else 0
    nv = nu + nl + nu + nr  # [u, lambda, t >= |u - u_plan|, s >= |du|]
    a_ub, b_ub = [], []

    def row(u_coef=None, lam=None, t=None, s=None):
        r = np.zeros(nv)
        if u_coef is not None:
            r[:nu] = u_coef
        if lam is not None:
            r[nu + lam] = -1.0
        if t is not None:
            r[nu + nl + t[0]] = t[1]
        if s is not None:
            r[nu + nl + nu + s[0]] = s[1]
        return r

    r_t = c.rho1 if prty < 0 else c.rho2
    r_t -= cfg.feas_margin
    vm = MODEL.v_max[0] - cfg.feas_margin
    for kk in range(1, n + 1):
        for ax in range(3):
            coef = np.zeros((n, 3))
            coef[:, ax] = pos[kk]
            for sgn in (1, -1):
                a_ub.append(row(sgn * coef.ravel()))
                b_ub.append(r_t + sgn * (x_plan[kk, ax] - p_free[kk, ax]))
            coef = np.zeros((n, 3))
            coef[:, ax] = vel[kk]
            for sgn in (1, -1):
                a_ub.append(row(sgn * coef.ravel()))
                b_ub.append(vm - sgn * x0[3 + ax])
    for kk in range(n + 1):
        # -prty H p_k - lambda_k <= g - margin - prty H p_avoid,k
        coef = -prty * np.outer(pos[kk], hd[kk])
        a_ub.append(row(coef.ravel(), lam=kk))
        b_ub.append(
            -c.delta
            - cfg.sep_margin
            - prty * hd[kk] @ x_avoid[kk, :3]
            + prty * hd[kk] @ p_free[kk]
        )
    for i in range(nu):
        e = np.zeros(nu)
        e[i] = 1.0
        a_ub.append(row(e, t=(i, -1.0)))
        b_ub.append(u_plan.ravel()[i])
        a_ub.append(row(-e, t=(i, -1.0)))
        b_ub.append(-u_plan.ravel()[i])
    for i in range(nr):
        e = np.zeros(nu)
        e[i + 3], e[i] = 1.0, -1.0
        a_ub.append(row(e, s=(i, -1.0)))
        b_ub.append(0.0)
        a_ub.append(row(-e, s=(i, -1.0)))
        b_ub.append(0.0)
    a_ub, b_ub = np.array(a_ub), np.array(b_ub)
    bounds = [(-U_MAX, U_MAX)] * nu + [(0, None)] * (nl + nu + nr)
    c1 = np.zeros(nv)
    c1[nu : nu + nl] = 1.0
    p1 = linprog(c1, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
    assert p1.status == 0
    cap = row(lam=np.arange(nl))
    cap[nu : nu + nl] = 1.0
    c2 = np.zeros(nv)
    c2[nu + nl : nu + nl + nu] = cfg.input_weight
    c2[nu + nl + nu :] = cfg.input_rate_weight
    p2 = linprog(
        c2,
        A_ub=np.vstack([a_ub, cap]),
        b_ub=np.append(b_ub, p1.fun + cfg.lex_tol),
        bounds=bounds,
        method="highs",
    )
    assert p2.status == 0
    return p1.fun, p2.fun


@pytest.mark.parametrize("rate", [0.0, 1e-4])
def test_input_objective_matches_an_independent_condensed_lexicographic_solve(rate):
    """The returned inputs minimise w_u sum|u - u_plan| + w_du sum|du| among the
    slack-optimal solutions: same optimum as two condensed LPs (dense, t >= |.|
    inequalities instead of split variables) solved by scipy, on a zero-slack case and
    on slack-demanding ones."""
    cfg = CampcConfig.smooth(input_rate_weight=rate)
    smooth = CampcSolver(MODEL, N, -1, config=cfg)
    probs = _problems()
    checked = demanding = 0
    for c, d in probs[0:1] + probs[1:8:2]:
        xa = MODEL.replay_plan(c.x2)
        rs = smooth.solve(c.x1, xa, c.rho1, d, c.delta)
        s_star, j_star = _independent_lexicographic(c, d, -1, cfg, c.x1, xa)
        assert rs.lp_objective == pytest.approx(s_star, abs=2 * cfg.lex_tol)
        j = cfg.input_weight * rs.input_deviation + cfg.input_rate_weight * rs.input_variation
        assert j == pytest.approx(j_star, rel=1e-4, abs=1e-7)
        checked += 1
        demanding += s_star > 1e-6
    assert checked == 5 and demanding >= 2


def test_greedy_smooth_pipeline_same_verdicts_smoother_inputs():
    """``greedy-smooth`` vs ``greedy`` on the same cases: the same separation verdicts
    and Algorithm 1 branches, UAS 1's slack optimum kept, and UAS 1's re-planned
    inputs do not chatter as greedy's do (total variation strictly lower wherever greedy's jump by
    more than u_max between two samples)."""
    faithful = make_pipeline("greedy", MODEL)
    smooth = make_pipeline("greedy-smooth", MODEL)
    assert smooth.name == "greedy-smooth"
    assert smooth.solvers.config.input_weight > 0  # the preset weights
    chatter = 0
    for c in CASES:
        rf, rs = faithful.resolve(c), smooth.resolve(c)
        assert rs.separated == rf.separated and rs.status is rf.status
        # exact slacks of LP-optimal points differ by up to sep_margin per step
        cfg = CampcConfig()
        assert abs(rs.slack1 - rf.slack1) <= cfg.lex_tol + (c.n_steps + 1) * cfg.sep_margin
        np.testing.assert_array_equal(rs.x1, MODEL.simulate(c.x1[0], rs.u1))
        if _max_step(rf.u1) > U_MAX:
            chatter += 1
            tv = [np.abs(np.diff(u, axis=0)).sum() for u in (rs.u1, rf.u1)]
            assert tv[0] < tv[1]
    assert chatter >= len(CASES) // 2
    # a campc_config without weights gets the preset; explicit weights are kept
    p = make_pipeline("greedy-smooth-rate", MODEL, campc_config=CampcConfig(input_weight=0.5))
    assert p.solvers.config.input_weight == 0.5 and p.solvers.config.input_rate_weight == 0.0
    p = make_pipeline("greedy-smooth-rate", MODEL, backend="highs")
    assert p.solvers.config.input_rate_weight > 0


def test_osqp_backend_reaches_the_same_slack():
    """The OSQP backend with an input objective (ADMM rarely converges on these LPs;
    the HiGHS fallback then answers): the same exact slack as the faithful HiGHS LP,
    and no chatter."""
    cfg = CampcConfig.smooth(backend="osqp")
    smooth = CampcSolver(MODEL, N, -1, config=cfg)
    faithful = CampcSolver(MODEL, N, -1)
    for c, d in _problems()[:2]:
        xa = MODEL.replay_plan(c.x2)
        rf = faithful.solve(c.x1, xa, c.rho1, d, c.delta)
        rs = smooth.solve(c.x1, xa, c.rho1, d, c.delta)
        assert rs.status is CampcStatus.OPTIMAL and rs.smoothed
        assert abs(rs.slack - rf.slack) <= cfg.osqp_gap_tol
        assert _max_step(rs.inputs) < U_MAX < _max_step(rf.inputs)


@pytest.mark.parametrize(
    "field, value",
    [
        ("input_weight", -1e-3),
        ("input_weight", float("nan")),
        ("input_rate_weight", float("inf")),
        ("lex_tol", 0.0),
        ("smooth_method", "greedy"),
    ],
)
def test_invalid_input_objective_settings_raise(field, value):
    with pytest.raises(ValueError, match=field):
        CampcConfig(**{field: value})


def _recorded_cases():
    """CA-MPC problems recorded in closed-loop case-study runs (segment separation, two
    further UAS or none, both priorities) where the faithful vertex's exact slack was a
    few mm below every smooth point's, from the row tightening alone."""
    data = np.load(Path(__file__).with_name("data") / "smooth_vertex_cases.npz")
    j = 0
    while f"c{j}_x_plan" in data:
        others = []
        m = 0
        while f"c{j}_other{m}_positions" in data:
            others.append((data[f"c{j}_other{m}_positions"], data[f"c{j}_other{m}_decisions"]))
            m += 1
        yield j, {k[len(f"c{j}_") :]: data[k] for k in data if k.startswith(f"c{j}_")}, others
        j += 1


def test_smooth_answer_is_kept_where_exact_slacks_differ_by_the_row_tightening():
    cfg = CampcConfig.smooth(segment_separation=True)
    faithful_cfg = CampcConfig(segment_separation=True)
    seen = 0
    for j, c, others in _recorded_cases():
        prty, n_others = int(c["prty"]), int(c["n_others"])
        args = (c["x_plan"], c["x_avoid"], float(c["rho"]), c["decisions"], float(c["delta"]))
        rf = CampcSolver(MODEL, N, prty, config=faithful_cfg, n_others=n_others).solve(
            *args, others
        )
        rs = CampcSolver(MODEL, N, prty, config=cfg, n_others=n_others).solve(*args, others)
        assert rf.status is CampcStatus.OPTIMAL and rs.status is CampcStatus.OPTIMAL, j
        assert rs.smoothed, j
        assert rs.lp_objective <= rf.lp_objective + cfg.lex_tol, j  # the LP's optimum
        assert rs.zero_slack or not rf.zero_slack, j  # separation from x_avoid kept
        # Within the tightening: sep_margin plus the segment margin, per step and row.
        rows = (1 + len(others)) * (N + 1)
        tightening = cfg.sep_margin + segment_excursion(MODEL.u_max, MODEL.dt)
        total = rs.slack + rs.others_slack
        assert total <= rf.slack + rf.others_slack + rows * tightening, j
        assert rs.input_variation < 0.25 * rf.input_variation, j  # the vertex chatters
        seen += total > rf.slack + rf.others_slack + 1e-6  # the case the old rule refused
    assert seen == j + 1


def test_a_screening_solve_stops_at_slack_and_is_the_full_solve_without_it():
    """``screen=True`` (the candidate search's first look at a decision sequence): a
    solve that leaves slack against the peer stops after one LP with that verdict, and
    a solve without slack is the full smooth one, bit for bit. Screening never reports
    a separation that the full solve does not find."""
    cfg = CampcConfig.smooth()
    full, screening = CampcSolver(MODEL, N, -1, config=cfg), CampcSolver(MODEL, N, -1, config=cfg)
    verdicts = set()
    for c, d in _problems():
        xa = MODEL.replay_plan(c.x2)
        rf = full.solve(c.x1, xa, c.rho1, d, c.delta)
        rs = screening.solve(c.x1, xa, c.rho1, d, c.delta, screen=True)
        assert rs.status.has_solution == rf.status.has_solution
        if not rf.status.has_solution:
            continue
        verdicts.add(rf.zero_slack)
        assert rf.zero_slack or not rs.zero_slack  # a screen never invents a separation
        if rs.zero_slack:
            np.testing.assert_array_equal(rs.inputs, rf.inputs)
            assert rs.lp_solves == rf.lp_solves and rs.smoothed
        else:
            assert rs.lp_solves == 1 < rf.lp_solves and not rs.smoothed
    assert verdicts == {True, False}  # both branches exercised
