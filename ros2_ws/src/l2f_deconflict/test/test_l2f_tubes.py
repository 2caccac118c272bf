"""Robustness tubes (Definition 2), Assumption 1 and the polyhedral faces."""

import numpy as np
import pytest

from l2f_core.geometry import Face, SeparationFaces, face_margins
from l2f_deconflict.tubes import (
    check_assumption1,
    difference_box,
    in_tube,
    tube_bounds,
    tube_violation,
)


def test_tube_membership_and_violation():
    plan = np.zeros((5, 6))
    plan[:, 0] = np.arange(5.0)
    lo, hi = tube_bounds(plan, 0.1)
    np.testing.assert_allclose(hi[:, 0] - lo[:, 0], 0.2)
    p = plan[:, :3].copy()
    p[2, 1] = 0.1  # on the boundary: inside
    assert in_tube(p, plan, 0.1)
    p[3, 2] = -0.1 - 2e-6  # 2 um out in z: outside the 1e-6 tolerance
    assert not in_tube(p, plan, 0.1)
    np.testing.assert_allclose(tube_violation(p, plan, 0.1), [0, 0, 0, 2e-6, 0], atol=1e-12)
    with pytest.raises(ValueError, match="rho"):
        tube_bounds(plan, -0.1)
    with pytest.raises(ValueError, match="planned"):
        tube_bounds(np.full((3, 6), np.nan), 0.1)
    with pytest.raises(ValueError, match="shape"):
        tube_violation(p[:3], plan, 0.1)


def test_difference_box_holds_every_pair_in_the_tubes():
    rng = np.random.default_rng(0)
    p1, p2 = rng.normal(size=(7, 3)), rng.normal(size=(7, 3))
    zlo, zhi = difference_box(p1, 0.05, p2, 0.07)
    for _ in range(200):
        q1 = p1 + rng.uniform(-0.05, 0.05, p1.shape)
        q2 = p2 + rng.uniform(-0.07, 0.07, p2.shape)
        assert np.all(q1 - q2 >= zlo - 1e-12) and np.all(q1 - q2 <= zhi + 1e-12)


def test_assumption1():
    ok = check_assumption1(0.05, 0.06, 0.1)
    assert ok.holds and ok.excess == pytest.approx(0.0) and ok.required == 0.05
    bad = check_assumption1(0.049, 0.2, 0.1)
    assert not bad.holds and bad.excess == pytest.approx(-0.001)
    assert "FAILS" in str(bad)
    with pytest.raises(ValueError, match="delta"):
        check_assumption1(0.05, 0.05, 0.0)
    with pytest.raises(ValueError, match="rho2"):
        check_assumption1(0.05, -1.0, 0.1)


def test_polyhedral_faces_generalise_the_cube():
    cube = SeparationFaces.cube(0.1)
    z = np.array([[0.3, -0.05, 0.0], [0.0, 0.0, -0.2]])
    np.testing.assert_allclose(cube.margins(z), face_margins(z, 0.1))
    assert np.argmax(cube.margins(z), axis=1).tolist() == [Face.X_POS, Face.Z_NEG]
    lo, hi = cube.box_extremes(np.array([-0.1, 0.0, 0.2]), np.array([0.1, 0.5, 0.3]))
    # H^{X_POS} z = -z_x in [-0.1, 0.1]; H^{Z_NEG} z = z_z in [0.2, 0.3]
    assert (lo[Face.X_POS], hi[Face.X_POS]) == pytest.approx((-0.1, 0.1))
    assert (lo[Face.Z_NEG], hi[Face.Z_NEG]) == pytest.approx((0.2, 0.3))
    with pytest.raises(ValueError, match="normals"):
        SeparationFaces(np.zeros((2, 3)), np.zeros(2))
    with pytest.raises(ValueError, match="offsets"):
        SeparationFaces(np.eye(3), np.zeros(2))
