"""PlanTrajectory: exact on samples and on cubic motion; holds at rest outside the plan."""

import numpy as np
import pytest

from l2f_sim.trajectory import PlanTrajectory


def _cubic(t):
    c = np.array([[0.1, -0.2, 1.0], [0.5, 0.3, 0.0], [-0.2, 0.1, 0.05], [0.03, -0.02, 0.01]])
    p = c[0] + np.outer(t, c[1]) + np.outer(t**2, c[2]) + np.outer(t**3, c[3])
    v = c[1] + np.outer(2 * t, c[2]) + np.outer(3 * t**2, c[3])
    a = 2 * c[2] + np.outer(6 * t, c[3])
    return p, v, a


def test_cubic_motion_is_reproduced_between_samples():
    dt, t0 = 0.1, 2.0
    k = np.arange(31)
    p, v, _ = _cubic(k * dt)
    traj = PlanTrajectory(t0, dt, p, v)
    rng = np.random.default_rng(0)
    for s in rng.uniform(1.0, 29.0, size=25):
        pe, ve, ae = _cubic(np.array([s * dt]))
        ps, vs, as_ = traj.sample(t0 + s * dt)
        np.testing.assert_allclose(ps, pe[0], atol=1e-12)
        np.testing.assert_allclose(vs, ve[0], atol=1e-12)
        # Central differences of a quadratic velocity are exact; linear in between.
        np.testing.assert_allclose(as_, ae[0], atol=1e-9)


def test_holds_at_rest_before_and_after():
    p = np.array([[0.0, 0.0, 1.0], [0.1, 0.0, 1.0], [0.3, 0.0, 1.0]])
    v = np.array([[0.0, 0, 0], [1.5, 0, 0], [0.0, 0, 0]])
    traj = PlanTrajectory(5.0, 0.1, p, v)
    for t, expect in ((0.0, p[0]), (4.999, p[0]), (5.2, p[2]), (99.0, p[2])):
        ps, vs, as_ = traj.sample(t)
        np.testing.assert_allclose(ps, expect)
        assert not vs.any() and not as_.any()
    np.testing.assert_allclose(traj.sample(5.1)[1], v[1])
    assert traj.end_time == pytest.approx(5.2)


def test_bad_input_names_the_field():
    with pytest.raises(ValueError, match="velocities must have the shape"):
        PlanTrajectory(0.0, 0.1, np.zeros((3, 3)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="positions must be finite"):
        PlanTrajectory(0.0, 0.1, np.full((3, 3), np.nan), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="dt must be > 0"):
        PlanTrajectory(0.0, 0.0, np.zeros((3, 3)), np.zeros((3, 3)))
