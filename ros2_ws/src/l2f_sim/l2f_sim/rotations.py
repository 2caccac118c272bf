"""Vectorised rotation helpers for fleets: quaternions (x, y, z, w) and rotation matrices.

All functions take a leading vehicle axis ``N`` and never loop in Python.
"""

from __future__ import annotations

import numpy as np


def _quadratic_forms() -> np.ndarray:
    """(16, 9) map from the products q_i q_j (x, y, z, w order) to the entries of R."""
    x, y, z, w = range(4)
    terms = {  # R[i, j] = sum of c * q_a * q_b
        (0, 0): [(1, w, w), (1, x, x), (-1, y, y), (-1, z, z)],
        (0, 1): [(2, x, y), (-2, w, z)],
        (0, 2): [(2, x, z), (2, w, y)],
        (1, 0): [(2, x, y), (2, w, z)],
        (1, 1): [(1, w, w), (-1, x, x), (1, y, y), (-1, z, z)],
        (1, 2): [(2, y, z), (-2, w, x)],
        (2, 0): [(2, x, z), (-2, w, y)],
        (2, 1): [(2, y, z), (2, w, x)],
        (2, 2): [(1, w, w), (-1, x, x), (-1, y, y), (1, z, z)],
    }
    m = np.zeros((16, 9))
    for (i, j), coeffs in terms.items():
        for c, a, b in coeffs:
            m[4 * a + b, 3 * i + j] += c
    return m


_QUAD = _quadratic_forms()
_C1 = np.array([1, 2, 0])
_C2 = np.array([2, 0, 1])


def quat_to_matrix(q_xyzw: np.ndarray) -> np.ndarray:
    """Rotation matrices of unit quaternions.

    Parameters
    ----------
    q_xyzw : (N, 4) array
        Unit quaternions, scalar last (PyBullet's order), body to world.

    Returns
    -------
    (N, 3, 3) array ``R`` with ``v_world = R @ v_body``.
    """
    q = np.asarray(q_xyzw, dtype=float)
    # Each entry of R is a quadratic form in q (homogeneous, exact for unit q): one
    # outer product and one matrix product for the whole fleet.
    outer = (q[:, :, None] * q[:, None, :]).reshape(-1, 16)
    return (outer @ _QUAD).reshape(-1, 3, 3)


def cross(a: np.ndarray, b: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Row-wise cross products of (N, 3) arrays (cheaper than ``np.cross`` for small N)."""
    c = a[:, _C1] * b[:, _C2] - a[:, _C2] * b[:, _C1]
    if out is None:
        return c
    out[...] = c
    return out


def yaw_to_quat(yaw: np.ndarray) -> np.ndarray:
    """Quaternions of pure rotations about world z.

    Parameters
    ----------
    yaw : (N,) array
        Yaw angles [rad].

    Returns
    -------
    (N, 4) quaternions (x, y, z, w).
    """
    half = 0.5 * np.asarray(yaw, dtype=float)
    q = np.zeros((half.shape[0], 4))
    q[:, 2] = np.sin(half)
    q[:, 3] = np.cos(half)
    return q


def yaw_of_matrix(r: np.ndarray) -> np.ndarray:
    """Yaw (ZYX Euler) of rotation matrices, (N, 3, 3) -> (N,) [rad]."""
    return np.arctan2(r[:, 1, 0], r[:, 0, 0])
