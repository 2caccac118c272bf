"""Fleet world API: spawning, rates, time, setpoint rejection, collisions, state arrays."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from l2f_sim.config import SimConfig
from l2f_sim.world import FleetWorld


def test_spawn_inside_another_names_both():
    with pytest.raises(ValueError, match=r"vehicle 7 .* overlaps vehicle 9"):
        FleetWorld([[0.0, 0.0, 1.0], [5.0, 0.0, 1.0], [0.1, 0.0, 1.01]], vehicle_ids=[7, 3, 9])
    # Just clear of each other (2 radii apart horizontally, or one height apart): fine.
    FleetWorld([[0.0, 0.0, 1.0], [0.121, 0.0, 1.0], [0.0, 0.0, 1.026]]).close()


def test_spawn_validation():
    with pytest.raises(ValueError, match="below the ground"):
        FleetWorld([[0.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match="initial_positions"):
        FleetWorld([[0.0, np.nan, 1.0]])
    with pytest.raises(ValueError, match="initial_positions"):
        FleetWorld([0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="vehicle_ids"):
        FleetWorld([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]], vehicle_ids=[4, 4])


@pytest.mark.parametrize(
    "physics_hz,control_hz", [(240, 50), (240, 100), (250, 48), (200, 40), (240, 0)]
)
def test_rate_checks(physics_hz, control_hz):
    with pytest.raises(ValueError, match="hz"):
        SimConfig(physics_hz=physics_hz, control_hz=control_hz)


@pytest.mark.parametrize("physics_hz,control_hz", [(240, 48), (240, 240), (480, 96), (1000, 500)])
def test_rates_that_divide(physics_hz, control_hz):
    cfg = SimConfig(physics_hz=physics_hz, control_hz=control_hz)
    assert cfg.steps_per_control * control_hz == physics_hz
    with FleetWorld([[0.0, 0.0, 1.0]], config=cfg) as world:
        world.step()
        assert world.time_s == pytest.approx(1.0 / control_hz)


def test_time_is_injected_and_exact():
    with FleetWorld([[0.0, 0.0, 1.0]], start_time_s=100.0) as world:
        assert world.time_s == 100.0
        for _ in range(50):
            result = world.step(0.1)
        assert result.time_s == world.time_s == pytest.approx(105.0, abs=1e-9)
        assert world.state().time_s == result.time_s
        with pytest.raises(ValueError, match="duration_s"):
            world.step(0.003)  # not a multiple of 1/240 s
        with pytest.raises(ValueError, match="duration_s"):
            world.step(-0.1)


def test_nan_setpoints_rejected_previous_kept():
    start = [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [2.0, 0.0, 1.0]]
    with FleetWorld(start) as world:
        good = np.array([[0.0, 0.5, 1.0], [1.0, 0.5, 1.0], [2.0, 0.5, 1.0]])
        assert not world.set_setpoints(good).any()
        world.step(3.0)
        bad = good + [[0.0, 0.5, 0.0]] * 3
        vel = np.zeros((3, 3))
        bad[0, 2] = np.nan
        vel[2, 1] = np.inf
        rejected = world.set_setpoints(bad, velocities=vel)
        np.testing.assert_array_equal(rejected, [True, False, True])
        held_pos, held_vel, _, _ = world.setpoints
        np.testing.assert_array_equal(held_pos[[0, 2]], good[[0, 2]])
        np.testing.assert_array_equal(held_pos[1], bad[1])
        assert np.all(np.isfinite(held_vel))
        world.step(3.0)
        # The rejected vehicles kept flying their previous setpoint.
        np.testing.assert_allclose(world.positions[[0, 2]], good[[0, 2]], atol=5e-3)
        np.testing.assert_allclose(world.positions[1], bad[1], atol=5e-3)
        # Subset updates by index; a NaN yaw is rejected too.
        rejected = world.set_setpoints([[5.0, 5.0, 1.0]], yaws=[np.nan], vehicles=[2])
        np.testing.assert_array_equal(rejected, [True])
        np.testing.assert_array_equal(world.rejected_counts, [1, 0, 2])
        with pytest.raises(ValueError, match="positions"):
            world.set_setpoints(np.zeros((2, 3)))
        with pytest.raises(ValueError, match="vehicles"):
            world.set_setpoints(np.zeros((1, 3)), vehicles=[3])


def test_head_on_collision_is_reported():
    with FleetWorld(
        [[-0.6, 0.0, 1.0], [0.6, 0.0, 1.0], [0.0, 3.0, 1.0]], vehicle_ids=[11, 12, 13]
    ) as world:
        # Each flies to the other's spawn point: they meet in the middle.
        world.set_setpoints([[0.6, 0.0, 1.0], [-0.6, 0.0, 1.0], [0.0, 3.0, 1.0]])
        events = []
        for _ in range(30):
            events += world.step(0.1).collisions
        assert len(events) >= 1
        first = events[0]
        assert (first.vehicle_a, first.vehicle_b) == (11, 12)
        assert (first.index_a, first.index_b) == (0, 1)
        assert 0.0 < first.time_s < 3.0
        gap = np.linalg.norm(first.position_a - first.position_b)
        assert gap <= 2 * world.params.collision_radius + 1e-3
        assert abs(first.contact_point[0]) < 0.1 and first.penetration >= 0.0
        assert world.collisions == tuple(events)
        # Each contact episode is one event, not one per physics step.
        assert len(events) < 10


def test_no_collision_when_paths_clear():
    with FleetWorld([[-0.6, 0.0, 1.0], [0.6, 0.3, 1.0]]) as world:
        world.set_setpoints([[0.6, 0.0, 1.0], [-0.6, 0.3, 1.0]])
        for _ in range(30):
            assert world.step(0.1).collisions == ()
        assert world.collisions == ()


def test_state_arrays_and_units():
    with FleetWorld([[0.0, 0.0, 1.0], [1.0, 1.0, 1.5]], initial_yaws=[0.0, np.pi / 2]) as world:
        world.set_setpoints([[0.5, 0.0, 1.0], [1.0, 1.0, 1.5]])
        world.step(0.5)
        st = world.state()
        assert st.positions.shape == (2, 3) and st.velocities.shape == (2, 3)
        assert st.quaternions_xyzw.shape == (2, 4) and st.body_rates.shape == (2, 3)
        assert st.motor_rpm.shape == (2, 4)
        np.testing.assert_allclose(np.linalg.norm(st.quaternions_xyzw, axis=1), 1.0)
        np.testing.assert_allclose(
            st.quaternions_xyzw[1], [0, 0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-3
        )
        assert st.velocities[0, 0] > 0.1  # moving towards +x
        with pytest.raises(ValueError):
            st.positions[0, 0] = 1.0  # read-only snapshot


def test_motor_speed_limits_checked():
    with FleetWorld([[0.0, 0.0, 1.0]]) as world:
        with pytest.raises(ValueError, match="rpm"):
            world.set_motor_speeds([[1e6, 0.0, 0.0, 0.0]])
        with pytest.raises(ValueError, match="rpm"):
            world.set_motor_speeds([[np.nan, 0.0, 0.0, 0.0]])


def test_core_imports_without_rclpy():
    # The core must not need rclpy: import every core module with rclpy made unimportable.
    src = Path(__file__).resolve().parents[1]
    code = (
        "import sys; sys.modules['rclpy'] = None\n"
        "import l2f_sim.params, l2f_sim.config, l2f_sim.controller, l2f_sim.mixer\n"
        "import l2f_sim.aero, l2f_sim.rotations, l2f_sim.state, l2f_sim.assets, l2f_sim.world\n"
        "w = l2f_sim.world.FleetWorld([[0, 0, 1.0]]); w.step(); w.close(); print('ok')\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=src,
        capture_output=True,
        text=True,
        timeout=60,
        env={"PYTHONPATH": str(src), "PATH": "/usr/bin:/bin"},
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith("ok")
