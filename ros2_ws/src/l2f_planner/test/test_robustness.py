"""Exact and smooth STL robustness: analytic cases, Theorem 1, Corollary 1, rtamt cross-check."""

import numpy as np
import pytest

from l2f_planner.robustness import robustness, robustness_signal
from l2f_planner.smooth import (
    smooth_error_bound,
    smooth_robustness,
    smooth_robustness_casadi,
    smooth_robustness_casadi_shifted,
)
from l2f_planner.stl import (
    Always,
    And,
    Box,
    Eventually,
    InBox,
    Not,
    Or,
    Separated,
    lift_boxes,
    to_rtamt,
)

GOAL = Box((1.0, -0.5, 0.5), (2.0, 0.5, 1.5))
WALL = Box((-0.1, -1.0, 0.0), (0.1, 1.0, 2.0))


def line(p0, p1, n=41):
    return np.linspace(p0, p1, n)


# ---------------------------------------------------------------- analytic values and signs


def test_box_signed_distance_inside_outside_and_corner():
    # inside: distance to the nearest face (inf-norm distance to the complement)
    assert GOAL.signed_distance([1.2, 0.0, 1.0]) == pytest.approx(0.2)
    # outside along one axis
    assert GOAL.signed_distance([0.7, 0.0, 1.0]) == pytest.approx(-0.3)
    # outside a corner: the inf-norm distance is the largest axis gap, not the Euclidean one
    assert GOAL.signed_distance([0.6, 0.8, 1.0]) == pytest.approx(-0.4)


def test_sign_matches_satisfaction_on_hand_built_trajectories():
    reach = InBox(GOAL).eventually(0, 40)
    avoid = Not(InBox(WALL)).always(0, 40)
    # straight through the wall into the goal centre: reaches (depth 0.5), hits the wall
    through = line([-1.5, 0.0, 1.0], [1.5, 0.0, 1.0])
    assert robustness(reach, through) == pytest.approx(0.5)
    assert robustness(avoid, through) == pytest.approx(-0.1)  # passes x = 0 at step 20
    assert robustness(reach & avoid, through) == pytest.approx(-0.1)
    # over the wall at z = 2.5: satisfies both
    over = np.vstack(
        [
            line([-1.5, 0, 1], [-0.5, 0, 2.5], 11)[:-1],
            line([-0.5, 0, 2.5], [0.5, 0, 2.5], 11)[:-1],
            line([0.5, 0, 2.5], [1.5, 0, 1.0], 21),
        ]
    )
    assert over.shape == (41, 3)
    # nearest approach at step 21, (0.55, 0, 2.425): gaps 0.45 in x and 0.425 in z, and
    # the inf-norm distance to the wall is the larger gap
    assert robustness(avoid, over) == pytest.approx(0.45)
    rho = robustness(reach & avoid, over)
    assert rho > 0 and rho == pytest.approx(0.45)
    # never reaching the goal: negative
    short = line([-1.5, 0, 1], [0.5, 0, 1])
    assert robustness(reach, short) == pytest.approx(-0.5)


def test_temporal_windows_use_the_interval():
    p = np.zeros((11, 3))
    p[7] = GOAL.centre  # in the goal only at step 7
    box = InBox(GOAL)
    assert robustness(box.eventually(0, 10), p) > 0
    assert robustness(box.eventually(0, 6), p) < 0
    assert robustness(box.eventually(7, 7), p) > 0
    assert robustness(box.always(7, 7), p) > 0
    assert robustness(box.always(6, 7), p) < 0
    sig = robustness_signal(box.eventually(0, 3), p)
    assert sig[4] > 0 and sig[3] < 0  # window [t, t+3] contains 7 only from t = 4


def test_separation_predicate_is_half_the_gap():
    p = np.zeros((2, 5, 3))
    p[1, :, 1] = 0.3
    sep = Separated(0, 1, 0.1)
    assert robustness(sep.always(0, 4), p) == pytest.approx(0.1)  # (0.3 - 0.1) / 2


def test_horizon_and_agent_checks():
    with pytest.raises(ValueError, match="horizon"):
        robustness(InBox(GOAL).eventually(0, 50), np.zeros((41, 3)))
    with pytest.raises(ValueError, match="agent"):
        robustness(InBox(GOAL, agent=2), np.zeros((2, 41, 3)))
    with pytest.raises(ValueError, match="finite"):
        robustness(InBox(GOAL), np.full((3, 3), np.nan))


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: Box((0, 0, 0), (1, 0, 1)), "axis 1"),
        (lambda: Box((0, 2, 0), (1, 1, 1)), "axis 1"),
        (lambda: InBox(GOAL).eventually(-1, 3), "negative"),
        (lambda: InBox(GOAL).always(4, 3), "reversed"),
        (lambda: And(()), "at least one"),
        (lambda: Separated(1, 1, 0.1), "differ"),
    ],
)
def test_formula_validation(make, match):
    with pytest.raises(ValueError, match=match):
        make()


# ---------------------------------------------------------------- random formulas


def random_formula(rng, depth, n_agents=1, horizon_left=10):
    if depth == 0 or rng.random() < 0.2:
        if n_agents > 1 and rng.random() < 0.3:
            a, b = rng.choice(n_agents, 2, replace=False)
            return Separated(int(a), int(b), float(rng.uniform(0.05, 0.5)))
        lo = rng.uniform(-1, 0.5, 3)
        return InBox(
            Box(tuple(lo), tuple(lo + rng.uniform(0.2, 1.5, 3))), int(rng.integers(n_agents))
        )
    op = rng.integers(5)
    if op == 0:
        return Not(random_formula(rng, depth - 1, n_agents, horizon_left))
    if op in (1, 2):
        args = tuple(
            random_formula(rng, depth - 1, n_agents, horizon_left)
            for _ in range(rng.integers(1, 4))
        )
        return And(args) if op == 1 else Or(args)
    a = int(rng.integers(0, horizon_left // 2 + 1))
    b = int(rng.integers(a, horizon_left + 1))
    arg = random_formula(rng, depth - 1, n_agents, horizon_left - b)
    return Eventually(arg, a, b) if op == 3 else Always(arg, a, b)


def test_exact_robustness_agrees_with_rtamt():
    rtamt = pytest.importorskip("rtamt")
    rng = np.random.default_rng(7)
    n_agents, n = 2, 13
    for _case in range(25):
        f = random_formula(rng, depth=3, n_agents=n_agents, horizon_left=n - 1)
        p = rng.uniform(-1.0, 1.5, size=(n_agents, n, 3))
        spec = rtamt.StlDiscreteTimeOfflineSpecification()
        data = {"time": list(range(n))}
        for j in range(n_agents):
            for i in range(3):
                spec.declare_var(f"p{j}_{i}", "float")
                data[f"p{j}_{i}"] = p[j, :, i].tolist()
        spec.spec = to_rtamt(f)
        spec.parse()
        expected = spec.evaluate(data)[0][1]
        assert robustness(f, p) == pytest.approx(expected, abs=1e-9), spec.spec


# ---------------------------------------------------------------- Corollary 1


def test_corollary1_random_trajectories_inside_the_tube_satisfy():
    rng = np.random.default_rng(3)
    checked = 0
    for _case in range(40):
        f = random_formula(rng, depth=3, n_agents=2, horizon_left=12)
        p = rng.uniform(-1.0, 1.5, size=(2, 13, 3))
        rho = robustness(f, p)
        if rho <= 1e-3:
            continue
        checked += 1
        # 200 trajectories within the tube (inf-norm < rho at every step, every agent);
        # half of them pushed to the tube's edge, where a wrong convention would fail
        e = rng.uniform(-1, 1, size=(200, 2, 13, 3))
        e[:100] = np.sign(e[:100])
        q = p + 0.999 * rho * e
        rq = robustness(f, q)
        assert np.all(rq > 0), f
        # robustness is 1-Lipschitz in the inf-norm of the joint signal
        assert np.all(np.abs(rq - rho) <= 0.999 * rho + 1e-12)
    assert checked >= 5


def test_separation_without_the_half_would_break_corollary1():
    # Two UAS 0.3 m apart, delta 0.1: the tube radius is 0.1, and moving each by 0.0999
    # towards the other leaves them 0.1002 apart, still separated. With the unhalved
    # margin 0.2 as radius, moving each by 0.19 would collide.
    p = np.zeros((2, 3, 3))
    p[1, :, 0] = 0.3
    f = Separated(0, 1, 0.1).always(0, 2)
    rho = robustness(f, p)
    q = p.copy()
    q[0, :, 0] += 0.999 * rho
    q[1, :, 0] -= 0.999 * rho
    assert robustness(f, q) > 0
    q[0, :, 0] = 0.19
    q[1, :, 0] = 0.3 - 0.19
    assert robustness(f, q) < 0


# ---------------------------------------------------------------- smooth robustness


def test_smooth_converges_to_exact_within_the_bound():
    rng = np.random.default_rng(11)
    for _case in range(15):
        f = random_formula(rng, depth=3, n_agents=2, horizon_left=10)
        p = rng.uniform(-1.0, 1.5, size=(30, 2, 11, 3))
        exact = robustness(f, p)
        errs = []
        for k in (1.0, 10.0, 100.0, 1000.0):
            err = np.abs(smooth_robustness(f, p, k) - exact)
            bound = smooth_error_bound(f, k)
            assert np.all(err <= bound + 1e-9)
            errs.append(err.max())
        assert errs[-1] <= smooth_error_bound(f, 1000.0) < 0.05
        assert errs[-1] <= errs[0]


def test_casadi_smooth_matches_numpy_smooth():
    import casadi as ca

    rng = np.random.default_rng(5)
    f = random_formula(rng, depth=3, n_agents=2, horizon_left=8)
    skeleton, boxes = lift_boxes(f)
    sym = [ca.SX.sym(f"p{j}", 9, 3) for j in range(2)]

    def box(node):
        return boxes[node.slot].lo, boxes[node.slot].hi

    expr = smooth_robustness_casadi(skeleton, sym, box, 7.0)
    fun = ca.Function("r", sym, [expr])
    p = rng.uniform(-1.0, 1.5, size=(2, 9, 3))
    assert float(fun(p[0], p[1])) == pytest.approx(smooth_robustness(f, p, 7.0), abs=1e-10)


def nested_smooth(f, p, t, k):
    """Reference smooth robustness, one log-sum-exp per operator (no merging)."""
    from scipy.special import logsumexp

    def smax(xs):
        return logsumexp(k * np.asarray(xs)) / k

    def smin(xs):
        return -smax([-x for x in xs])

    if isinstance(f, InBox):
        q = p[f.agent, t]
        return smin(list(q - np.asarray(f.box.lo)) + list(np.asarray(f.box.hi) - q))
    if isinstance(f, Separated):
        z = p[f.agent_a, t] - p[f.agent_b, t]
        return 0.5 * (smax(list(z) + list(-z)) - f.delta)
    if isinstance(f, Not):
        return -nested_smooth(f.arg, p, t, k)
    if isinstance(f, And | Or):
        vals = [nested_smooth(a, p, t, k) for a in f.args]
    else:
        vals = [nested_smooth(f.arg, p, s, k) for s in range(t + f.a, t + f.b + 1)]
    if len(vals) == 1:
        return vals[0]
    return smin(vals) if isinstance(f, And | Always) else smax(vals)


def test_merged_log_sum_exps_equal_the_nested_operators():
    # smooth.py merges chains of same-kind soft operators into one log-sum-exp: exact
    rng = np.random.default_rng(21)
    f = InBox(GOAL).eventually(0, 4) & (~InBox(WALL)).always(0, 6) & InBox(WALL).always(1, 3)
    cases = [f, ~(f | InBox(GOAL))] + [
        random_formula(rng, depth=4, n_agents=2, horizon_left=8) for _ in range(25)
    ]
    for g in cases:
        p = rng.uniform(-1.0, 1.5, size=(2, 9, 3))
        want = nested_smooth(g, p, 0, 6.0)
        assert smooth_robustness(g, p, 6.0) == pytest.approx(want, abs=1e-9)


def test_shifted_casadi_smooth_is_exact_for_any_shift():
    import casadi as ca

    rng = np.random.default_rng(8)
    for _case in range(10):
        f = random_formula(rng, depth=3, n_agents=2, horizon_left=8)
        skeleton, boxes = lift_boxes(f)
        sym = [ca.SX.sym(f"p{j}", 9, 3) for j in range(2)]

        def box(node, boxes=boxes):
            return boxes[node.slot].lo, boxes[node.slot].hi

        stable = smooth_robustness_casadi(skeleton, sym, box, 7.0)
        rho, c, c_values = smooth_robustness_casadi_shifted(skeleton, sym, box, 7.0)
        x = ca.vertcat(*[ca.vec(s) for s in sym])
        fun = ca.Function("r", [x, c], [rho, ca.gradient(rho, x)])
        ref = ca.Function("s", [x], [stable, ca.gradient(stable, x), c_values])
        p = rng.uniform(-1.0, 1.5, size=(2 * 27,))
        v_ref, g_ref, shifts = (np.asarray(o, dtype=float).ravel() for o in ref(p))
        assert shifts.size == c.numel()
        for c_val in (shifts, shifts + rng.uniform(-3, 3, shifts.size), np.zeros(shifts.size)):
            v, g = (np.asarray(o, dtype=float).ravel() for o in fun(p, c_val))
            assert v[0] == pytest.approx(v_ref[0], abs=1e-10)
            np.testing.assert_allclose(g, g_ref, atol=1e-9)
