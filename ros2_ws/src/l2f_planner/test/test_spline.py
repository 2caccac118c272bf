"""Free-end min-jerk segments, the waypoint spline and its precomputed linear map."""

import numpy as np
import pytest
from scipy.optimize import minimize

from l2f_core.min_jerk import (
    evaluate_quintic,
    free_end_coefficients,
    quintic_coefficients,
    rest_to_rest,
    waypoint_spline,
)
from l2f_planner.spline_map import WaypointSplineMap, rest_end_spline, waypoint_steps_for


def jerk_cost(c, T):
    # integral over [0, T] of jerk^2 for p = sum c_j t^j, per axis, summed
    t = np.linspace(0.0, T, 2001)
    jerk = 6 * c[3] + 24 * c[4] * t[:, None] + 60 * c[5] * t[:, None] ** 2
    return float(np.trapezoid((jerk**2).sum(axis=1), t))


def test_free_end_segment_boundary_conditions_and_optimality():
    rng = np.random.default_rng(0)
    p0, v0, a0, pf = rng.normal(size=(4, 3))
    T = 1.3
    c = free_end_coefficients(p0, v0, a0, pf, T)
    p, v, a = evaluate_quintic(c, np.array([0.0, T]))
    np.testing.assert_allclose([p[0], v[0], a[0], p[1]], [p0, v0, a0, pf], atol=1e-12)
    # natural boundary conditions of a free end velocity and acceleration: jerk(T) = snap(T) = 0
    jerk_T = 6 * c[3] + 24 * c[4] * T + 60 * c[5] * T**2
    snap_T = 24 * c[4] + 120 * c[5] * T
    np.testing.assert_allclose(jerk_T, 0.0, atol=1e-9)
    np.testing.assert_allclose(snap_T, 0.0, atol=1e-9)

    # no other end velocity / acceleration gives less jerk (the fixed-end quintic, optimised)
    def cost(x):
        return jerk_cost(quintic_coefficients(p0, v0, a0, pf, x[:3], x[3:], T), T)

    best = minimize(cost, np.zeros(6), method="BFGS").fun
    assert jerk_cost(c, T) == pytest.approx(best, rel=1e-4)


def test_waypoint_spline_passes_waypoints_and_is_c2():
    rng = np.random.default_rng(1)
    steps = waypoint_steps_for(40, 10)
    assert steps == (10, 20, 30, 40)
    w = rng.normal(size=(4, 3))
    p, v, a = waypoint_spline([0, 0, 1], [0.5, 0, 0], [0, 0, 0], w, steps, 0.1)
    assert p.shape == v.shape == a.shape == (41, 3)
    np.testing.assert_allclose(p[list(steps)], w, atol=1e-12)
    # velocity and acceleration continuous at the joins: compare with a fine evaluation of
    # each side of the join
    for m, k in enumerate(steps[:-1]):
        prev = waypoint_spline([0, 0, 1], [0.5, 0, 0], [0, 0, 0], w[: m + 1], steps[: m + 1], 0.1)
        np.testing.assert_allclose(prev[1][-1], v[k], atol=1e-12)
        np.testing.assert_allclose(prev[2][-1], a[k], atol=1e-12)


def test_uneven_last_segment():
    assert waypoint_steps_for(45, 10) == (10, 20, 30, 40, 45)
    assert waypoint_steps_for(5, 10) == (5,)


def test_linear_map_equals_direct_evaluation():
    rng = np.random.default_rng(2)
    steps = waypoint_steps_for(37, 8)
    smap = WaypointSplineMap.build(0.1, steps)
    w = rng.normal(size=(3, len(steps), 3))
    s0 = rng.normal(size=(3, 3, 3))
    p, v, a = smap.sample(w, s0)
    for b in range(3):
        ref = waypoint_spline(s0[b, 0], s0[b, 1], s0[b, 2], w[b], steps, 0.1)
        for got, want in zip((p[b], v[b], a[b]), ref):
            np.testing.assert_allclose(got, want, atol=1e-9)
    with pytest.raises(ValueError, match="waypoints must be"):
        smap.sample(w[:, :2], s0)


def test_rest_to_rest_unchanged():
    p, v = rest_to_rest([0, 0, 0], [1, 2, 3], 2.0, 0.1)
    np.testing.assert_allclose(p[0], [0, 0, 0])
    np.testing.assert_allclose(p[-1], [1, 2, 3], atol=1e-12)
    np.testing.assert_allclose(v[[0, -1]], 0.0, atol=1e-12)
    # the classic min-jerk peak speed 15/8 * distance / T at mid-flight
    np.testing.assert_allclose(v[10], np.array([1, 2, 3]) * 15 / 16, atol=1e-12)


def test_rest_end_spline_stops_on_the_last_waypoint():
    rng = np.random.default_rng(3)
    steps = waypoint_steps_for(40, 10)
    w = rng.normal(size=(4, 3))
    s0 = rng.normal(size=(3, 3))
    p, v, a = rest_end_spline(s0[0], s0[1], s0[2], w, steps, 0.1)
    np.testing.assert_allclose(p[list(steps)], w, atol=1e-12)
    np.testing.assert_allclose(v[-1], 0.0, atol=1e-12)
    np.testing.assert_allclose(a[-1], 0.0, atol=1e-12)
    # the segments before the last are the free-end ones; C2 at the last join
    free = waypoint_spline(s0[0], s0[1], s0[2], w, steps, 0.1)
    for got, want in zip((p, v, a), free):
        np.testing.assert_allclose(got[:31], want[:31], atol=1e-12)
    assert np.abs(free[1][-1]).max() > 0.1  # the free-end spline does not stop there
    c = quintic_coefficients(p[30], v[30], a[30], w[-1], np.zeros(3), np.zeros(3), 1.0)
    _, v_fine, a_fine = evaluate_quintic(c, np.array([0.0]))
    np.testing.assert_allclose(v_fine[0], v[30], atol=1e-12)
    np.testing.assert_allclose(a_fine[0], a[30], atol=1e-12)
    # one waypoint: a single rest-to-rest-like quintic from the initial state
    p1, v1, _ = rest_end_spline([0, 0, 0], [0, 0, 0], [0, 0, 0], [[1, 2, 3]], (20,), 0.1)
    ref_p, ref_v = rest_to_rest([0, 0, 0], [1, 2, 3], 2.0, 0.1)
    np.testing.assert_allclose(p1, ref_p, atol=1e-12)
    np.testing.assert_allclose(v1, ref_v, atol=1e-12)


def test_rest_end_map_equals_direct_evaluation_and_fit_inverts_it():
    rng = np.random.default_rng(4)
    steps = waypoint_steps_for(45, 10)
    smap = WaypointSplineMap.build(0.1, steps, end_at_rest=True)
    assert smap.end_at_rest
    w = rng.normal(size=(len(steps), 3))
    s0 = rng.normal(size=(3, 3))
    got = smap.sample(w, s0)
    for g, want in zip(got, rest_end_spline(s0[0], s0[1], s0[2], w, steps, 0.1)):
        np.testing.assert_allclose(g, want, atol=1e-9)
    # the least-squares fit of a sampled spline gives its waypoints back
    np.testing.assert_allclose(smap.fit(got[0], s0), w, atol=1e-8)
    with pytest.raises(ValueError, match="positions must be"):
        smap.fit(got[0][:-1], s0)
