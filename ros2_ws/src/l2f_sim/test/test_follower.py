"""A vehicle following a whole trajectory (FleetWorld.set_trajectory): without the lateral
lead it flies exactly what a 10 Hz extrapolated setpoint stream gives; with the attitude
loop's lead it tracks the CA-MPC's piecewise-constant accelerations several times tighter."""

import numpy as np
import pytest

from l2f_sim.config import SetpointHold, SimConfig
from l2f_sim.trajectory import ZohTrajectory
from l2f_sim.world import FleetWorld

DT = 0.1


def _bang_bang(seed: int, steps: int = 40) -> ZohTrajectory:
    """A revision-like trajectory from hover at 1 m: after 0.3 s, horizontal inputs held
    2-5 steps at a time within +-4 m/s^2 (an LP's vertices), gentle vertical ones."""
    rng = np.random.default_rng(seed)
    u = np.zeros((steps, 3))
    k = 3
    while k < steps:
        n = int(rng.integers(2, 6))
        u[k : k + n] = np.r_[rng.uniform(-4.0, 4.0, 2), rng.uniform(-1.0, 1.0)]
        k += n
    x = np.zeros((steps + 1, 6))
    x[0, 2] = 1.0
    for k in range(steps):
        x[k + 1, 3:6] = x[k, 3:6] + DT * u[k]
        x[k + 1, 0:3] = x[k, 0:3] + DT * x[k, 3:6] + 0.5 * DT**2 * u[k]
    return ZohTrajectory(0.0, DT, x)


def _fly(traj: ZohTrajectory, lead: float | None, stream: bool) -> np.ndarray:
    """Largest inf-norm error [m] against ``traj`` over its span, sampled at 240 Hz."""
    cfg = SimConfig(setpoint_hold=SetpointHold.EXTRAPOLATE, lateral_lead_s=lead)
    errors = []
    with FleetWorld([traj.states[0, 0:3]], config=cfg) as world:
        if not stream:
            world.set_trajectory(0, traj)
        for k in range(int(round(traj.end_time / cfg.physics_dt))):
            t = world.time_s
            if stream and k % 24 == 0:  # the node's 10 Hz setpoints, each on a step
                p, v, a = traj.sample(t)
                world.set_setpoints(p[None], v[None], a[None])
            world.step(cfg.physics_dt)
            errors.append(np.max(np.abs(world.positions[0] - traj.sample(world.time_s)[0])))
    return np.array(errors)


def test_without_lead_the_follower_flies_the_setpoint_stream():
    traj = _bang_bang(5)
    followed, streamed = _fly(traj, 0.0, stream=False), _fly(traj, None, stream=True)
    np.testing.assert_allclose(followed, streamed, atol=1e-9)
    assert streamed.max() > 0.04  # the attitude loop's lag: what the lead is for


def test_the_lateral_lead_tracks_piecewise_constant_accelerations_tighter():
    for seed in (5, 6, 8):
        traj = _bang_bang(seed)
        plain, led = _fly(traj, 0.0, stream=False), _fly(traj, None, stream=False)
        assert led.max() < plain.max() / 3.0, (seed, led.max(), plain.max())
        assert np.median(led) < np.median(plain) / 3.0


def test_a_setpoint_or_a_motor_command_ends_following():
    traj = _bang_bang(5)
    with FleetWorld([traj.states[0, 0:3]], vehicle_ids=[4]) as world:
        assert world.lateral_lead_s == pytest.approx(36.0 / 400.0)  # k_rate / k_attitude
        world.set_trajectory(0, traj)
        world.step(0.5)
        assert world.following.tolist() == [True]
        world.set_setpoints([[0.0, 0.0, 1.0]])
        assert world.following.tolist() == [False]
        world.set_trajectory(0, traj)
        world.set_motor_speeds(np.full((1, 4), world.mixer.min_rpm))
        assert world.following.tolist() == [False]
        world.set_trajectory(0, traj)
        world.step(0.25)
        world.set_trajectory(0, None)  # stop: hold the trajectory's setpoint of now
        p, v, a, _ = world.setpoints
        want = traj.sample(world.time_s)
        for got, ref in zip((p[0], v[0], a[0]), want):
            np.testing.assert_allclose(got, ref, atol=1e-12)
        assert world.following.tolist() == [False]
        with pytest.raises(ValueError, match="ZohTrajectory or None"):
            world.set_trajectory(0, traj.states)
        with pytest.raises(ValueError, match="vehicles must be unique indices"):
            world.set_trajectory(1, traj)


@pytest.mark.parametrize("lead", [-0.01, 1.5, float("nan"), True])
def test_lateral_lead_is_validated(lead):
    with pytest.raises(ValueError, match=r"lateral_lead_s must be None or in \[0, 1\] s"):
        SimConfig(lateral_lead_s=lead)
