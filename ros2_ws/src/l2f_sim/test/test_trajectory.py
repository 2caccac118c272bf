"""PlanTrajectory: exact on samples and on cubic motion; holds at rest outside the plan.
ZohTrajectory: the exact ZOH evaluation of a look-ahead, as its CA-MPC node sends it."""

import numpy as np
import pytest

from l2f_sim.trajectory import PlanTrajectory, ZohTrajectory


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


def _revised_intended():
    """A CA-MPC node's intended trajectory: a 1.5 m plan with a revision adopted at step 12."""
    from l2f_deconflict.protocol import IntendedTrajectory, PlanGrid

    dt = 0.1
    t = dt * np.arange(41)
    s = t / t[-1]
    pos = np.outer(10 * s**3 - 15 * s**4 + 6 * s**5, [1.5, 0.0, 0.0]) + [0.0, 0.0, 1.0]
    vel = np.outer((30 * s**2 - 60 * s**3 + 30 * s**4) / t[-1], [1.5, 0.0, 0.0])
    intended = IntendedTrajectory(PlanGrid(0.0, dt, np.hstack([pos, vel]), 0.2, dt))
    rng = np.random.default_rng(3)
    base = intended.at_steps(np.arange(12, 33))
    u = rng.uniform(-3.0, 3.0, size=(20, 3))
    rev = np.empty_like(base)
    rev[0] = base[0]
    for k in range(20):
        rev[k + 1, 3:6] = rev[k, 3:6] + dt * u[k]
        rev[k + 1, 0:3] = rev[k, 0:3] + dt * rev[k, 3:6] + 0.5 * dt**2 * u[k]
    intended.adopt(12, rev)
    return intended, dt


def test_zoh_trajectory_of_a_look_ahead_gives_the_setpoints_its_node_sends():
    # The simulator's follower flies a UAS on its look-ahead (the intended states from the
    # look-ahead's first step): the same exact ZOH evaluation as the node's own setpoints,
    # off the grid and across a revision and its blend back onto the plan.
    intended, dt = _revised_intended()
    ks = np.arange(8, 49)
    traj = ZohTrajectory(ks[0] * dt, dt, intended.at_steps(ks))
    for t in np.array([0.8, 0.813, 1.2, 1.25, 1.9999, 2.37, 3.3, 4.0, 4.05, 4.799]):
        sent = intended.setpoint(t)
        p, v, a = traj.sample(t)
        np.testing.assert_allclose(p, sent.position, atol=1e-12)
        np.testing.assert_allclose(v, sent.velocity, atol=1e-12)
        np.testing.assert_allclose(a, sent.acceleration, atol=1e-9)
        np.testing.assert_allclose(traj.acceleration(t), sent.acceleration, atol=1e-9)
    first = traj.sample(0.5)  # before t0: the first state, as at t0
    np.testing.assert_allclose(first[0], traj.states[0, 0:3])
    np.testing.assert_allclose(first[1], traj.states[0, 3:6])
    p, v, a = traj.sample(traj.end_time + 0.5)  # after the end: at rest at the last position
    np.testing.assert_allclose(p, traj.states[-1, 0:3])
    assert not v.any() and not a.any() and not traj.acceleration(traj.end_time + 0.5).any()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"states": np.zeros((1, 6))}, r"states must be \(M\+1, 6\) with M >= 1, got \(1, 6\)"),
        ({"states": np.zeros((4, 3))}, r"states must be \(M\+1, 6\)"),
        ({"states": np.full((4, 6), np.nan)}, "states must be finite"),
        ({"dt": 0.0}, r"dt must be > 0, got 0.0"),
        ({"t0": np.inf}, r"t0 must be finite, got inf"),
    ],
)
def test_zoh_trajectory_rejects_bad_input(kwargs, message):
    args = {"t0": 0.0, "dt": 0.1, "states": np.zeros((4, 6))} | kwargs
    with pytest.raises(ValueError, match=message):
        ZohTrajectory(**args)
