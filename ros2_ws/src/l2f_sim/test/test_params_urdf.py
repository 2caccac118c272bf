"""The URDF, the parameter dataclass and the mixer agree with each other and with physics."""

import xml.etree.ElementTree as ET

import numpy as np
import pybullet as p
import pytest

from l2f_sim.assets import urdf_path
from l2f_sim.mixer import Mixer
from l2f_sim.params import GRAVITY, CrazyflieParams
from l2f_sim.world import FleetWorld

P = CrazyflieParams()


def test_public_figures():
    assert (P.mass, P.arm, P.kf, P.km, P.thrust_to_weight) == (
        0.027,
        0.0397,
        3.16e-10,
        7.94e-12,
        2.25,
    )
    assert (P.ixx, P.iyy, P.izz) == (1.4e-5, 1.4e-5, 2.17e-5)
    # Rotors on the diagonals, at the arm length from the centre of mass.
    np.testing.assert_allclose(np.linalg.norm(P.rotor_positions, axis=1), P.arm, rtol=1e-12)
    np.testing.assert_allclose(np.abs(P.rotor_positions[:, :2]), P.arm / np.sqrt(2.0))


def test_urdf_matches_params():
    root = ET.parse(urdf_path()).getroot()
    base = root.find("link[@name='base_link']")
    assert float(base.find("inertial/mass").get("value")) == P.mass
    inertia = base.find("inertial/inertia")
    assert [float(inertia.get(k)) for k in ("ixx", "iyy", "izz")] == [P.ixx, P.iyy, P.izz]
    assert [float(inertia.get(k)) for k in ("ixy", "ixz", "iyz")] == [0.0, 0.0, 0.0]
    cyl = base.find("collision/geometry/cylinder")
    assert float(cyl.get("radius")) == P.collision_radius
    assert float(cyl.get("length")) == P.collision_height
    hubs = []
    for i in range(4):
        joint = root.find(f"joint[@name='rotor{i}_joint']")
        assert joint.get("type") == "fixed"
        hubs.append([float(v) for v in joint.find("origin").get("xyz").split()])
        assert float(root.find(f"link[@name='rotor{i}_link']/inertial/mass").get("value")) == 0.0
    np.testing.assert_allclose(hubs, P.rotor_positions, atol=1e-6)


def test_loaded_body_has_the_figures():
    with FleetWorld([[0.0, 0.0, 1.0]]) as world:
        cid, body = world.client_id, world.body_ids[0]
        info = p.getDynamicsInfo(body, -1, physicsClientId=cid)
        assert p.getNumJoints(body, physicsClientId=cid) == 0  # rotor links merged
        assert info[0] == pytest.approx(P.mass, rel=1e-12)
        np.testing.assert_allclose(info[2], [P.ixx, P.iyy, P.izz], rtol=1e-12)
        np.testing.assert_allclose(info[3], 0.0, atol=1e-12)  # centre of mass at the origin


def test_hover_and_max_speed_analytic():
    w_h = P.hover_rpm()
    assert 4.0 * P.kf * w_h**2 == pytest.approx(P.mass * GRAVITY, rel=1e-12)
    assert 4.0 * P.kf * P.max_rpm() ** 2 == pytest.approx(2.25 * P.mass * GRAVITY, rel=1e-12)
    assert w_h == pytest.approx(14_476, abs=1)  # sqrt(0.027 * 9.81 / (4 * 3.16e-10))


def test_mixer_round_trip_and_signs():
    mixer = Mixer(P)
    rng = np.random.default_rng(3)
    thrust = P.mass * GRAVITY * rng.uniform(0.8, 1.2, 20)
    torque = rng.uniform(-1, 1, (20, 3)) * np.array([2e-4, 2e-4, 2e-5])
    rpm = mixer.rpm_from_wrench(thrust, torque)
    t2, tau2 = mixer.wrench_from_rpm(rpm)
    np.testing.assert_allclose(t2, thrust, rtol=1e-12)
    np.testing.assert_allclose(tau2, torque, rtol=1e-9, atol=1e-15)
    # A positive roll torque (about +x) speeds up the rotors on the +y side (2, 3).
    rpm = mixer.rpm_from_wrench(np.array([0.26]), np.array([[1e-4, 0.0, 0.0]]))[0]
    assert rpm[2] > rpm[1] and rpm[3] > rpm[0]
    # Clipping to the motor limits.
    rpm = mixer.rpm_from_wrench(np.array([10.0, -1.0]), np.zeros((2, 3)))
    np.testing.assert_allclose(rpm[0], mixer.max_rpm)
    np.testing.assert_allclose(rpm[1], mixer.min_rpm)


@pytest.mark.parametrize("field", ["mass", "arm", "kf", "izz", "collision_radius"])
def test_params_reject_bad_values(field):
    with pytest.raises(ValueError, match=field):
        CrazyflieParams(**{field: -1.0})
    with pytest.raises(ValueError, match=field):
        CrazyflieParams(**{field: float("nan")})
