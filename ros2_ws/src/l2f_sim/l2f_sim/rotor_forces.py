"""Rotor forces and torques of every vehicle, built from motor speeds and applied to PyBullet.

:class:`RotorForces` turns (N, 4) motor speeds into body-frame forces and torques: per
rotor (four thrusts at the rotor positions and the reaction torque about body z) or as
one net wrench at the centre of mass, plus, when enabled, ground effect, rotor drag and
downwash. It holds them as Python lists and re-applies them every physics step, because
PyBullet clears external forces after each step.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from .aero import (
    downwash_force_world,
    drag_force_body,
    ground_effect_clip_height,
    ground_effect_thrust,
)
from .config import ForceModel, SimConfig
from .params import CrazyflieParams

_ZERO3 = [0.0, 0.0, 0.0]


class RotorForces:
    """The forces and torques held over a control period, per vehicle.

    Parameters
    ----------
    n_vehicles : int
    params : CrazyflieParams
        Rotor positions, thrust and torque coefficients.
    config : SimConfig
        Force model and aerodynamic effects.
    max_rpm : float
        The mixer's upper motor speed [rpm] (bounds the ground-effect model).
    """

    def __init__(
        self, n_vehicles: int, params: CrazyflieParams, config: SimConfig, max_rpm: float
    ) -> None:
        self.n_vehicles = n_vehicles
        self.params = params
        self.effects = config.effects
        self.per_rotor = config.force_model is ForceModel.PER_ROTOR
        self._ge_clip = ground_effect_clip_height(params, max_rpm)
        self._rotor_pos = [r.tolist() for r in params.rotor_positions]
        # (4, 3) maps: rotor thrusts [N] -> body torque r_i x (0, 0, f_i), and squared
        # speeds [rpm^2] -> reaction torque (0, 0, s_i km w_i^2).
        r = params.rotor_positions
        self._moment_map = np.column_stack([r[:, 1], -r[:, 0], np.zeros(4)])
        self._yaw_map = np.zeros((4, 3))
        self._yaw_map[:, 2] = params.km * params.yaw_signs
        self._force_lists: list = []
        self._torque_lists: list = []
        self._extra_lists: list = [None] * n_vehicles

    def build(self, rpm, pos, vel, rot, with_effects: bool) -> None:
        """Forces and torques for motor speeds ``rpm`` (N, 4) in the states given.

        ``pos`` (N, 3) [m], ``vel`` (N, 3) [m/s] and ``rot`` (N, 3, 3) body-to-world
        rotations are read only ``with_effects`` (aerodynamic effects enabled).
        """
        prm = self.params
        w2 = rpm * rpm
        rotor_thrust = prm.kf * w2  # (N, 4) [N]
        body_force = None
        if with_effects:
            fx = self.effects
            body_force = np.zeros((self.n_vehicles, 3))
            if fx.ground_effect:
                rotor_thrust = rotor_thrust + ground_effect_thrust(
                    rpm, pos, rot, prm, self._ge_clip
                )
            if fx.drag:
                body_force += drag_force_body(rpm, vel, rot, prm)
            if fx.downwash:
                dw = downwash_force_world(pos, prm)
                body_force += np.einsum("nji,nj->ni", rot, dw)
        yaw_torque = w2 @ self._yaw_map  # (N, 3) [N m], reaction torques about body z
        if self.per_rotor:
            forces = np.zeros((self.n_vehicles, 4, 3))
            forces[:, :, 2] = rotor_thrust
            self._force_lists = forces.tolist()
            self._torque_lists = yaw_torque.tolist()
            self._extra_lists = (
                [None] * self.n_vehicles if body_force is None else body_force.tolist()
            )
        else:
            force = np.zeros((self.n_vehicles, 3))
            force[:, 2] = rotor_thrust.sum(axis=1)
            if body_force is not None:
                force += body_force
            # Moments of the rotor thrusts about the centre of mass, r_i x (0, 0, f_i).
            self._force_lists = force.tolist()
            self._torque_lists = (rotor_thrust @ self._moment_map + yaw_torque).tolist()

    def apply(self, cid: int, bodies) -> None:
        """Apply the held forces and torques to ``bodies`` for the next physics step."""
        aef, aet, lf = p.applyExternalForce, p.applyExternalTorque, p.LINK_FRAME
        # Positional arguments, the last one physicsClientId: keywords cost ~2x per call,
        # and these calls are most of the time per step.
        if self.per_rotor:
            r0, r1, r2, r3 = self._rotor_pos
            for b, (f0, f1, f2, f3), extra, torque in zip(
                bodies, self._force_lists, self._extra_lists, self._torque_lists
            ):
                aef(b, -1, f0, r0, lf, cid)
                aef(b, -1, f1, r1, lf, cid)
                aef(b, -1, f2, r2, lf, cid)
                aef(b, -1, f3, r3, lf, cid)
                if extra is not None:
                    aef(b, -1, extra, _ZERO3, lf, cid)
                aet(b, -1, torque, lf, cid)
        else:
            for b, f, torque in zip(bodies, self._force_lists, self._torque_lists):
                aef(b, -1, f, _ZERO3, lf, cid)
                aet(b, -1, torque, lf, cid)
