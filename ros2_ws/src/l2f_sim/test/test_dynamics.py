"""Open-loop dynamics against analytic results: hover thrust, free fall, torques, effects."""

import numpy as np
import pybullet as p
import pytest

from l2f_sim.aero import (
    RPM_TO_RAD_S,
    downwash_force_world,
    ground_effect_clip_height,
    ground_effect_thrust,
)
from l2f_sim.config import AeroEffects, ForceModel, SimConfig
from l2f_sim.params import GRAVITY, CrazyflieParams
from l2f_sim.rotations import quat_to_matrix
from l2f_sim.world import FleetWorld

P = CrazyflieParams()
MODELS = list(ForceModel)


@pytest.mark.parametrize("force_model", MODELS)
def test_hover_speed_carries_the_weight(force_model):
    cfg = SimConfig(force_model=force_model)
    with FleetWorld([[0.0, 0.0, 1.0]], config=cfg, initial_yaws=[0.3]) as world:
        world.set_motor_speeds(np.full((1, 4), P.hover_rpm()))
        world.step(2.0)
        # Four rotors at hover speed: thrust = weight exactly, so nothing moves.
        np.testing.assert_allclose(world.positions, [[0.0, 0.0, 1.0]], atol=1e-9)
        np.testing.assert_allclose(world.velocities, 0.0, atol=1e-9)
        np.testing.assert_allclose(world.body_rates, 0.0, atol=1e-9)


def test_free_fall_matches_g_t2_over_2():
    cfg = SimConfig(ground_plane=False)
    with FleetWorld([[0.0, 0.0, 10.0]], config=cfg) as world:
        world.set_motor_speeds(np.zeros((1, 4)))
        dt = world.physics_dt
        for k in (24, 120, 240):  # 0.1 s, 0.5 s, 1 s
            world.step(k * dt - world.time_s)
            t = world.time_s
            z = world.positions[0, 2]
            # PyBullet's semi-implicit Euler: exactly -g dt^2 k (k + 1) / 2 ...
            assert z - 10.0 == pytest.approx(-GRAVITY * dt**2 * k * (k + 1) / 2, abs=1e-9)
            # ... which is g t^2 / 2 plus its first-order error g t dt / 2.
            assert abs((10.0 - z) - GRAVITY * t**2 / 2) <= GRAVITY * t * dt / 2 + 1e-9
            assert world.velocities[0, 2] == pytest.approx(-GRAVITY * t, rel=1e-9)
        np.testing.assert_allclose(world.positions[0, :2], 0.0, atol=1e-12)


@pytest.mark.parametrize("force_model", MODELS)
def test_torques_and_thrust_from_motor_speeds(force_model):
    # Yawed and rolled body, motor speeds with roll, pitch and yaw differentials: after one
    # step from rest, body rates = J^-1 tau dt and acceleration = R (T/m) e_z - g e_z.
    rpm = P.hover_rpm() * np.array([[1.05, 0.97, 1.02, 0.99]])
    w2 = rpm[0] ** 2
    tau = P.allocation_matrix[1:] @ w2
    thrust = P.kf * w2.sum()
    cfg = SimConfig(force_model=force_model, ground_plane=False)
    with FleetWorld([[0.0, 0.0, 5.0]], config=cfg) as world:
        q = p.getQuaternionFromEuler([0.2, -0.1, 0.7])
        world.reset_state([0], [[0.0, 0.0, 5.0]], quaternions_xyzw=[q])
        world.set_motor_speeds(rpm)
        world.step(world.physics_dt)
        dt = world.physics_dt
        np.testing.assert_allclose(
            world.body_rates[0], tau / np.array([P.ixx, P.iyy, P.izz]) * dt, rtol=1e-6
        )
        r = quat_to_matrix(np.array([q]))[0]
        acc = r[:, 2] * thrust / P.mass - np.array([0.0, 0.0, GRAVITY])
        np.testing.assert_allclose(world.velocities[0], acc * dt, rtol=1e-6, atol=1e-12)


def test_per_rotor_and_net_wrench_fly_the_same():
    runs = []
    for force_model in MODELS:
        with FleetWorld([[0.0, 0.0, 1.0]], config=SimConfig(force_model=force_model)) as world:
            world.set_setpoints([[0.8, -0.4, 1.5]], yaws=[0.5])
            world.step(2.0)
            st = world.state()
            runs.append(np.concatenate([st.positions[0], st.quaternions_xyzw[0]]))
    np.testing.assert_allclose(runs[0], runs[1], atol=1e-9)


def _one_step_velocity_change(effects, positions, velocity, rpm_scale=1.0, yaw=0.0):
    cfg = SimConfig(effects=effects, ground_plane=False, force_model=ForceModel.NET_WRENCH)
    n = len(positions)
    with FleetWorld(positions, config=cfg, initial_yaws=[yaw] * n) as world:
        world.reset_state(
            np.arange(n), positions, world.quaternions_xyzw, velocities=[velocity] * n
        )
        world.set_motor_speeds(np.full((n, 4), rpm_scale * P.hover_rpm()))
        world.step(world.physics_dt)
        return (world.velocities - np.asarray(velocity)) / world.physics_dt


def test_drag_opposes_body_velocity():
    v = [1.0, -0.5, 0.2]
    acc = _one_step_velocity_change(AeroEffects(drag=True), [[0, 0, 5.0]], v, yaw=0.4)[0]
    # Level body yawed by 0.4: the drag matrix rotates with the body.
    c, s = np.cos(0.4), np.sin(0.4)
    r = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    coeff = np.diag([P.drag_coeff_xy, P.drag_coeff_xy, P.drag_coeff_z])
    spin = 4 * P.hover_rpm() * RPM_TO_RAD_S
    expected = -spin * r @ coeff @ r.T @ np.array(v) / P.mass
    np.testing.assert_allclose(acc, expected, rtol=1e-6)
    assert np.dot(acc, v) < 0.0
    no_drag = _one_step_velocity_change(AeroEffects(), [[0, 0, 5.0]], v)[0]
    np.testing.assert_allclose(no_drag, 0.0, atol=1e-9)


def test_ground_effect_lifts_near_the_ground():
    z = 0.05
    acc = _one_step_velocity_change(AeroEffects(ground_effect=True), [[0, 0, z]], [0, 0, 0])[0]
    rpm = np.full((1, 4), P.hover_rpm())
    clip = ground_effect_clip_height(P, P.max_rpm())
    extra = ground_effect_thrust(rpm, np.array([[0, 0, z]]), np.eye(3)[None], P, clip).sum()
    gain = P.ground_effect_coeff * (P.prop_radius / (4 * max(z, clip))) ** 2
    assert extra == pytest.approx(P.mass * GRAVITY * gain, rel=1e-12)
    assert acc[2] == pytest.approx(extra / P.mass, rel=1e-6)
    # Below the clip height the gain is held at 4/15 instead of growing as 1 / h^2.
    assert P.ground_effect_coeff * (P.prop_radius / (4 * clip)) ** 2 == pytest.approx(4 / 15)
    low = ground_effect_thrust(rpm, np.array([[0, 0, 0.0]]), np.eye(3)[None], P, clip).sum()
    assert low == pytest.approx(4 / 15 * P.mass * GRAVITY, rel=1e-9)
    high = _one_step_velocity_change(AeroEffects(ground_effect=True), [[0, 0, 3.0]], [0, 0, 0])
    assert 0.0 < high[0, 2] < 0.01 * acc[2]  # decays as 1 / h^2


def test_downwash_pushes_the_lower_vehicle_down():
    pos = [[0.0, 0.0, 1.0], [0.0, 0.0, 2.0]]
    acc = _one_step_velocity_change(AeroEffects(downwash=True), pos, [0, 0, 0])
    expected = downwash_force_world(np.array(pos), P)[:, 2] / P.mass
    c1 = P.downwash_coeffs[0]
    assert expected[0] == pytest.approx(-c1 * (P.prop_radius / 4.0) ** 2 / P.mass, rel=1e-12)
    np.testing.assert_allclose(acc[:, 2], expected, rtol=1e-6, atol=1e-9)
    assert acc[1, 2] == pytest.approx(0.0, abs=1e-9)  # the upper vehicle feels nothing
