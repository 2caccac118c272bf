"""Optional aerodynamic effects, vectorised over a fleet (models of gym-pybullet-drones).

The three models and their coefficients are the ones published with gym-pybullet-drones
(Panerati et al., IROS 2021), which fits them to Crazyflie 2.x data; they are
re-implemented here from their equations.

* drag: ``F_b = -(sum_i w_i) C_d (R^T v)`` with ``w_i`` in rad/s and ``C_d`` diagonal;
* ground effect: each rotor gains ``kf w_i^2 C_ge (r_p / (4 h_i))^2`` at hub height
  ``h_i``, ``h_i`` clipped from below, and only while upright;
* downwash: a vehicle ``dz > 0`` below another and ``dxy`` aside of it is pushed down by
  ``C1 (r_p / (4 dz))^2 exp(-(dxy / (C2 dz + C3))^2 / 2)``.
"""

from __future__ import annotations

import numpy as np

from .params import CrazyflieParams

RPM_TO_RAD_S = 2.0 * np.pi / 60.0
"""Conversion from rpm to rad/s."""


def drag_force_body(
    rpm: np.ndarray, velocities: np.ndarray, rotations: np.ndarray, params: CrazyflieParams
) -> np.ndarray:
    """Rotor-induced drag in the body frame.

    Parameters
    ----------
    rpm : (N, 4) motor speeds [rpm].
    velocities : (N, 3) velocities [m/s, world frame].
    rotations : (N, 3, 3) body-to-world rotations.
    params : CrazyflieParams

    Returns
    -------
    (N, 3) drag forces [N, body frame].
    """
    coeff = np.array([params.drag_coeff_xy, params.drag_coeff_xy, params.drag_coeff_z])
    v_body = np.einsum("nji,nj->ni", rotations, velocities)
    spin = RPM_TO_RAD_S * rpm.sum(axis=1)
    return -spin[:, None] * coeff * v_body


def ground_effect_clip_height(params: CrazyflieParams, max_rpm: float) -> float:
    """Hub height below which the ground-effect gain is held constant [m].

    The height at which the gain ``C_ge (r_p / (4 h))^2`` reaches 4/15 (the clip of
    gym-pybullet-drones, written there through the maximum thrust), which avoids the
    ``1 / h^2`` singularity at the ground.
    """
    max_thrust = 4.0 * params.kf * max_rpm**2
    return float(
        0.25
        * params.prop_radius
        * np.sqrt(15.0 * max_rpm**2 * params.kf * params.ground_effect_coeff / max_thrust)
    )


def ground_effect_thrust(
    rpm: np.ndarray,
    positions: np.ndarray,
    rotations: np.ndarray,
    params: CrazyflieParams,
    clip_height: float,
) -> np.ndarray:
    """Extra thrust of each rotor near the ground plane z = 0.

    Parameters
    ----------
    rpm : (N, 4) motor speeds [rpm].
    positions : (N, 3) centre-of-mass positions [m, ENU].
    rotations : (N, 3, 3) body-to-world rotations.
    params : CrazyflieParams
    clip_height : float
        Lower clip of the hub height [m], see :func:`ground_effect_clip_height`.

    Returns
    -------
    (N, 4) extra thrust per rotor along body z [N]; zero for vehicles not upright.
    """
    hub_z = positions[:, 2:3] + np.einsum("nk,rk->nr", rotations[:, 2, :], params.rotor_positions)
    h = np.maximum(hub_z, clip_height)
    gain = params.ground_effect_coeff * (params.prop_radius / (4.0 * h)) ** 2
    upright = (rotations[:, 2, 2] > 0.0)[:, None]
    return np.where(upright, params.kf * rpm**2 * gain, 0.0)


def downwash_force_world(positions: np.ndarray, params: CrazyflieParams) -> np.ndarray:
    """Downwash of every vehicle on the vehicles below it.

    Parameters
    ----------
    positions : (N, 3) positions [m, ENU].
    params : CrazyflieParams

    Returns
    -------
    (N, 3) forces [N, world frame] (only the z component is non-zero).
    """
    c1, c2, c3 = params.downwash_coeffs
    # dz[i, j] = height of j above i; only pairs with j above i and within 10 m act.
    dz = positions[None, :, 2] - positions[:, None, 2]
    dxy = np.hypot(
        positions[None, :, 0] - positions[:, None, 0],
        positions[None, :, 1] - positions[:, None, 1],
    )
    active = (dz > 0.0) & (dxy < 10.0)
    safe_dz = np.where(active, dz, 1.0)
    alpha = c1 * (params.prop_radius / (4.0 * safe_dz)) ** 2
    beta = c2 * safe_dz + c3
    # beta crosses zero at dz = -c3 / c2: the plume is then a line, no push aside of it.
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(np.abs(beta) > 1e-9, dxy / beta, np.inf)
    push = np.where(active, alpha * np.exp(-0.5 * ratio**2), 0.0)
    out = np.zeros_like(positions, dtype=float)
    out[:, 2] = -push.sum(axis=1)
    return out
