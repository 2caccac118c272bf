"""Physical parameters of the Crazyflie 2.x quadrotor in its X (``cf2x``) configuration.

Sources of the figures (each field's docstring repeats which one it comes from):

* [BC] Bitcraze, *Crazyflie 2.1 datasheet*: take-off mass 27 g, X layout.
* [F15] J. Foerster, *System Identification of the Crazyflie 2.0 Nano Quadrocopter*,
  BSc thesis, ETH Zurich, 2015: thrust and torque coefficients, inertia.
* [GPD] J. Panerati et al., *Learning to Fly -- a Gym Environment with PyBullet Physics for
  Reinforcement Learning of Multi-agent Quadcopter Control*, IROS 2021
  (gym-pybullet-drones), which uses the [F15] figures for its ``cf2x`` model and publishes
  the arm length, thrust-to-weight ratio, collision envelope, drag, ground-effect and
  downwash coefficients reproduced here. Only these public numbers are carried over; the
  URDF and the code of this package are written independently.

Frames: body ``x`` forward, ``y`` left, ``z`` up (FLU); world ENU. Rotor speeds are in
revolutions per minute [rpm] because [F15]'s coefficients are stated per rpm^2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GRAVITY = 9.81
"""Standard gravity [m/s^2] (the value of :mod:`l2f_core.model`)."""


@dataclass(frozen=True)
class CrazyflieParams:
    """Rigid-body and rotor figures of one Crazyflie 2.x (``cf2x``, X configuration).

    Rotor ``i`` sits at ``arm / sqrt(2) * (sx_i, sy_i, 0)`` in the body frame with
    ``(sx, sy) = (+1, -1), (-1, -1), (-1, +1), (+1, +1)`` (front-right, back-right,
    back-left, front-left) and produces a thrust ``kf * w_i^2`` along body ``z`` and a
    reaction torque ``s_i * km * w_i^2`` about body ``z`` with ``s = (-1, +1, -1, +1)``
    (the rotor numbering and spin convention of [GPD]'s ``cf2x``).
    """

    mass: float = 0.027
    """Take-off mass [kg] ([BC], [F15])."""
    arm: float = 0.0397
    """Distance from the centre of mass to each rotor axis [m] ([GPD])."""
    kf: float = 3.16e-10
    """Thrust coefficient, thrust = kf * w^2 [N/rpm^2] ([F15], as used by [GPD])."""
    km: float = 7.94e-12
    """Rotor drag-torque coefficient, torque = km * w^2 [N m/rpm^2] ([F15], as used by [GPD])."""
    thrust_to_weight: float = 2.25
    """Maximum total thrust over weight [-] ([GPD]); fixes the motor speed limit."""
    ixx: float = 1.4e-5
    """Principal moment of inertia about body x [kg m^2] ([F15], as used by [GPD])."""
    iyy: float = 1.4e-5
    """Principal moment of inertia about body y [kg m^2] ([F15], as used by [GPD])."""
    izz: float = 2.17e-5
    """Principal moment of inertia about body z [kg m^2] ([F15], as used by [GPD])."""
    min_rpm: float = 0.0
    """Lowest commandable motor speed [rpm] (motors may stop)."""
    collision_radius: float = 0.06
    """Radius of the cylindrical collision envelope, rotor discs included [m] ([GPD])."""
    collision_height: float = 0.025
    """Height of the cylindrical collision envelope [m] ([GPD])."""
    prop_radius: float = 2.31348e-2
    """Propeller radius [m] ([GPD]); used by ground effect and downwash."""
    drag_coeff_xy: float = 9.1785e-7
    """Rotor-induced drag per unit summed rotor speed, body x and y [kg/rad] ([GPD])."""
    drag_coeff_z: float = 10.311e-7
    """Rotor-induced drag per unit summed rotor speed, body z [kg/rad] ([GPD])."""
    ground_effect_coeff: float = 11.36859
    """Ground-effect gain ``C_ge`` of ``kf w^2 C_ge (r_prop / (4 h))^2`` [-] ([GPD])."""
    downwash_coeffs: tuple[float, float, float] = (2267.18, 0.16, -0.11)
    """Downwash model ``(C1 [N], C2 [-], C3 [m])`` of [GPD] (see :mod:`l2f_sim.aero`)."""

    def __post_init__(self) -> None:
        for name in (
            "mass",
            "arm",
            "kf",
            "km",
            "thrust_to_weight",
            "ixx",
            "iyy",
            "izz",
            "collision_radius",
            "collision_height",
            "prop_radius",
        ):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0.0:
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if self.thrust_to_weight <= 1.0:
            raise ValueError(f"thrust_to_weight must be > 1, got {self.thrust_to_weight!r}")
        if not np.isfinite(self.min_rpm) or self.min_rpm < 0.0:
            raise ValueError(f"min_rpm must be finite and >= 0, got {self.min_rpm!r}")
        for name in ("drag_coeff_xy", "drag_coeff_z", "ground_effect_coeff"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0.0:
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")

    @property
    def inertia(self) -> np.ndarray:
        """(3, 3) inertia tensor about the centre of mass, body frame [kg m^2]."""
        return np.diag([self.ixx, self.iyy, self.izz])

    @property
    def rotor_positions(self) -> np.ndarray:
        """(4, 3) rotor hub positions in the body frame [m]."""
        s = self.arm / np.sqrt(2.0)
        return np.array([[s, -s, 0.0], [-s, -s, 0.0], [-s, s, 0.0], [s, s, 0.0]])

    @property
    def yaw_signs(self) -> np.ndarray:
        """(4,) sign of each rotor's reaction torque about body z [-]."""
        return np.array([-1.0, 1.0, -1.0, 1.0])

    def weight(self, gravity: float = GRAVITY) -> float:
        """Weight ``m g`` [N]."""
        return self.mass * gravity

    def hover_rpm(self, gravity: float = GRAVITY) -> float:
        """Motor speed at which four rotors carry the weight [rpm]."""
        return float(np.sqrt(self.weight(gravity) / (4.0 * self.kf)))

    def max_rpm(self, gravity: float = GRAVITY) -> float:
        """Motor speed limit, from the thrust-to-weight ratio [rpm]."""
        return float(np.sqrt(self.thrust_to_weight * self.weight(gravity) / (4.0 * self.kf)))

    def max_thrust(self, gravity: float = GRAVITY) -> float:
        """Total thrust at the motor speed limit [N]."""
        return self.thrust_to_weight * self.weight(gravity)

    @property
    def allocation_matrix(self) -> np.ndarray:
        """(4, 4) map from squared rotor speeds [rpm^2] to ``[T, tau_x, tau_y, tau_z]``.

        ``T`` is the collective thrust along body z [N]; ``tau`` the body torque [N m]
        of the four thrusts at the rotor positions (``r_i x kf w_i^2 e_z``) plus the
        rotor reaction torques.
        """
        r = self.rotor_positions
        return np.vstack(
            [
                np.full(4, self.kf),
                self.kf * r[:, 1],
                -self.kf * r[:, 0],
                self.km * self.yaw_signs,
            ]
        )
