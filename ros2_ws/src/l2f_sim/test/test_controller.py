"""Closed-loop behaviour of the cascaded controller in the PyBullet world.

Measured on this machine with the default gains (48 Hz controller, 240 Hz physics):
hover drift 0 m (exact model), 0.4 mm with all aerodynamic effects on; 1 m lateral step:
overshoot < 0.1 %, 2 % settling 1.98 s; 0.5 m vertical step: overshoot 0.05 %, settling
1.60 s. Min-jerk rest-to-rest tracked from 10 Hz setpoints (p, v, a), inf-norm error
against the continuous plan at every physics step:

=====================================  ==============  ==============
setpoint handling                      1 m in 4 s      2 m in 2 s
=====================================  ==============  ==============
held as sent (ZERO_ORDER, default)     19.8 mm         117 mm
EXTRAPOLATE                            9.4 mm          106 mm
EXTRAPOLATE + estimate_jerk            2.6 mm          40 mm
EXTRAPOLATE + exact jerks given        1.6 mm          27 mm
=====================================  ==============  ==============
"""

import numpy as np
import pytest

from l2f_core.min_jerk import evaluate_quintic, quintic_coefficients, rest_to_rest
from l2f_sim.config import AeroEffects, SetpointHold, SimConfig
from l2f_sim.controller import CascadedController, ControllerGains
from l2f_sim.params import CrazyflieParams
from l2f_sim.rotations import quat_to_matrix
from l2f_sim.world import FleetWorld

TUBE_BUDGET_ZOH_M = 0.025
"""Inf-norm tracking error budget, 10 Hz setpoints held as sent (measured 19.8 mm)."""
TUBE_BUDGET_EXTRAPOLATED_M = 0.012
"""Same with SetpointHold.EXTRAPOLATE (measured 9.4 mm)."""
TUBE_BUDGET_JERK_ESTIMATED_M = 0.005
"""Same with SetpointHold.EXTRAPOLATE and estimate_jerk (measured 2.6 mm)."""


@pytest.mark.parametrize(
    "effects", [AeroEffects(), AeroEffects(drag=True, ground_effect=True, downwash=True)]
)
def test_hover_holds_altitude_for_10_s(effects):
    start = np.array([[0.0, 0.0, 1.0], [0.3, 0.0, 1.8]])  # with downwash on the lower one
    cfg = SimConfig(effects=effects)
    with FleetWorld(start, initial_yaws=[0.0, 1.0], config=cfg) as world:
        worst = 0.0
        for _ in range(100):
            world.step(0.1)
            worst = max(worst, np.abs(world.positions - start).max())
        assert world.time_s == pytest.approx(10.0)
        assert worst < 0.01


def _step_metrics(t, y, y0, y1):
    size = y1 - y0
    overshoot = max(0.0, (np.max((y - y0) / size) - 1.0))
    outside = np.flatnonzero(np.abs(y - y1) > 0.02 * abs(size))
    settling = t[outside[-1]] if outside.size else 0.0
    return overshoot, settling


def test_position_step_settles():
    with FleetWorld([[0.0, 0.0, 1.0]]) as world:
        world.set_setpoints([[1.0, 0.0, 1.5]])
        t, traj = [], []
        for _ in range(48 * 5):
            world.step()
            t.append(world.time_s)
            traj.append(world.positions[0])
        t, traj = np.array(t), np.array(traj)
    ox, sx = _step_metrics(t, traj[:, 0], 0.0, 1.0)
    oz, sz = _step_metrics(t, traj[:, 2], 1.0, 1.5)
    assert ox < 0.05 and oz < 0.05
    assert sx < 2.5 and sz < 2.5
    np.testing.assert_allclose(traj[-1], [1.0, 0.0, 1.5], atol=1e-3)
    assert np.abs(traj[:, 1]).max() < 1e-6  # no cross-coupling into y


def test_yaw_step_settles():
    with FleetWorld([[0.0, 0.0, 1.0]]) as world:
        world.set_setpoints([[0.0, 0.0, 1.0]], yaws=[1.0])
        world.step(3.0)
        assert world.yaws[0] == pytest.approx(1.0, abs=0.01)
        np.testing.assert_allclose(world.positions[0], [0.0, 0.0, 1.0], atol=0.01)


def _fly_min_jerk(cfg, distance=1.0, duration=4.0, give_jerks=False):
    p0, dt = np.array([0.0, 0.0, 1.0]), 0.1
    pf = p0 + [distance, 0.0, 0.0]
    pos, vel = rest_to_rest(p0, pf, duration, dt)
    zero = np.zeros(3)
    coeffs = quintic_coefficients(p0, zero, zero, pf, zero, zero, duration)
    t = np.arange(len(pos)) * dt
    _, _, acc = evaluate_quintic(coeffs, t)
    jerk = (t[:, None] ** np.arange(3)) @ (np.array([6.0, 24.0, 60.0])[:, None] * coeffs[3:])
    jerk[-1] = 0.0  # at rest after the end
    errors = []
    with FleetWorld([p0], config=cfg) as world:
        for k in range(len(pos) + 20):  # 2 s of hover at the end
            j = min(k, len(pos) - 1)
            world.set_setpoints(
                pos[j : j + 1],
                vel[j : j + 1],
                acc[j : j + 1],
                jerks=jerk[j : j + 1] if give_jerks else None,
            )
            for _ in range(24):  # compare with the continuous plan at every physics step
                world.step(world.physics_dt)
                planned, _, _ = evaluate_quintic(coeffs, np.array([min(world.time_s, duration)]))
                errors.append(np.abs(world.positions[0] - planned[0]).max())
        final = world.positions[0]
    return max(errors), final, pf


def test_min_jerk_tracking_within_tube_budget():
    worst, final, pf = _fly_min_jerk(SimConfig())
    assert worst < TUBE_BUDGET_ZOH_M
    assert worst > 0.005  # the 10 Hz hold does cost something: the budget is not vacuous
    np.testing.assert_allclose(final, pf, atol=2e-3)


def test_extrapolated_setpoints_track_tighter():
    worst_zoh, _, _ = _fly_min_jerk(SimConfig())
    worst, final, pf = _fly_min_jerk(SimConfig(setpoint_hold=SetpointHold.EXTRAPOLATE))
    assert worst < TUBE_BUDGET_EXTRAPOLATED_M
    assert worst < 0.7 * worst_zoh
    np.testing.assert_allclose(final, pf, atol=2e-3)


def test_jerk_feedforward_tracks_tighter_still():
    cfg = SimConfig(setpoint_hold=SetpointHold.EXTRAPOLATE, estimate_jerk=True)
    estimated, final, pf = _fly_min_jerk(cfg)
    assert estimated < TUBE_BUDGET_JERK_ESTIMATED_M
    np.testing.assert_allclose(final, pf, atol=2e-3)
    given, _, _ = _fly_min_jerk(SimConfig(setpoint_hold=SetpointHold.EXTRAPOLATE), give_jerks=True)
    assert given < estimated
    # An aggressive flight (peak 1.9 m/s, 2.9 m/s^2): the lag terms dominate without jerk.
    plain, _, _ = _fly_min_jerk(SimConfig(), distance=2.0, duration=2.0)
    better, _, _ = _fly_min_jerk(cfg, distance=2.0, duration=2.0)
    assert 0.09 < plain < 0.14
    assert better < 0.05


def test_jerk_estimate_is_the_backward_difference():
    cfg = SimConfig(estimate_jerk=True)
    with FleetWorld([[0.0, 0.0, 1.0]], config=cfg) as world:
        world.set_setpoints([[0.0, 0.0, 1.0]], accelerations=[[0.1, 0.0, 0.0]])
        world.step(0.1)
        world.set_setpoints([[0.0, 0.0, 1.0]], accelerations=[[0.3, -0.2, 0.0]])
        np.testing.assert_allclose(world.setpoint_jerks, [[2.0, -2.0, 0.0]], rtol=1e-9)
        world.step(1.0)  # a gap beyond the horizon: no difference across it
        world.set_setpoints([[0.0, 0.0, 1.0]], accelerations=[[0.0, 0.0, 0.0]])
        np.testing.assert_allclose(world.setpoint_jerks, 0.0)


def test_lost_stream_stops_an_extrapolating_vehicle():
    cfg = SimConfig(setpoint_hold=SetpointHold.EXTRAPOLATE, extrapolation_horizon_s=0.2)
    with FleetWorld([[0.0, 0.0, 1.0]], config=cfg) as world:
        world.set_setpoints([[0.0, 0.0, 1.0]], velocities=[[0.5, 0.0, 0.0]])
        world.step(4.0)  # no setpoint for 4 s: stops 0.5 * 0.2 = 0.1 m ahead
        np.testing.assert_allclose(world.positions[0], [0.1, 0.0, 1.0], atol=5e-3)
        np.testing.assert_allclose(world.velocities[0], 0.0, atol=5e-3)


def test_vectorised_controller_equals_per_vehicle_runs():
    rng = np.random.default_rng(7)
    n = 12
    q = rng.normal(size=(n, 4)) * [0.2, 0.2, 1.0, 1.0]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    args = (
        rng.normal(size=(n, 3)),
        rng.normal(size=(n, 3)),
        quat_to_matrix(q),
        rng.normal(size=(n, 3)),
        rng.normal(size=(n, 3)),
        rng.normal(size=(n, 3)),
        rng.normal(size=(n, 3)),
        rng.uniform(-np.pi, np.pi, n),
    )
    jerks = rng.normal(size=(n, 3))
    gains = ControllerGains(ki=[0.4, 0.4, 0.8])
    fleet = CascadedController(n, gains=gains)
    together = [fleet.compute(*args, dt=0.02, sp_jerks=jerks) for _ in range(3)]
    for i in range(n):
        single = CascadedController(1, gains=gains)
        for step in range(3):
            rpm = single.compute(*(a[i : i + 1] for a in args), dt=0.02, sp_jerks=jerks[i : i + 1])
            np.testing.assert_allclose(rpm[0], together[step][i], rtol=1e-12)
    mixer = fleet.mixer
    assert np.all((together[0] >= mixer.min_rpm) & (together[0] <= mixer.max_rpm))


def test_hover_command_at_rest_is_hover_speed():
    ctl = CascadedController(2)
    zero = np.zeros((2, 3))
    pos = np.array([[0.0, 0.0, 1.0], [2.0, 0.0, 1.0]])
    rpm = ctl.compute(
        pos, zero, np.tile(np.eye(3), (2, 1, 1)), zero, pos, zero, zero, np.zeros(2), dt=1 / 48
    )
    np.testing.assert_allclose(rpm, CrazyflieParams().hover_rpm(), rtol=1e-12)


@pytest.mark.parametrize(
    "kwargs,field",
    [
        ({"kp": [1.0, -1.0, 1.0]}, "kp"),
        ({"k_rate": float("nan")}, "k_rate"),
        ({"max_tilt": 2.0}, "max_tilt"),
    ],
)
def test_gains_reject_bad_values(kwargs, field):
    with pytest.raises(ValueError, match=field):
        ControllerGains(**kwargs)
