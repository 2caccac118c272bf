"""Cascaded low-level flight controller, vectorised over a fleet in numpy.

Per control tick, for all ``N`` vehicles at once (no Python loop over vehicles):

1. position loop: ``a_des = a_ff + Kp (p_sp - p) + Kv (v_sp - v) + Ki int(p_sp - p)``
   (integral clamped for anti-windup);
2. thrust vector ``F = m (a_des + g e_z)``, its tilt limited to ``max_tilt``; desired
   attitude ``R_d`` with body z along ``F`` and heading the setpoint yaw; collective
   thrust ``T = F . (R e_z)`` (projected on the current body z), clipped to ``[0, T_max]``;
3. attitude loop on SO(3) (Lee, Leok and McClamroch, CDC 2010):
   ``tau = J (-K_R e_R - K_w (w - R^T R_d w_d)) + w x J w`` with
   ``e_R = vee(R_d^T R - R^T R_d) / 2``, ``w`` the body rates and ``w_d`` the desired
   rates: zero, or from a jerk feed-forward when one is given (Mellinger and Kumar,
   ICRA 2011);
4. mixer: squared rotor speeds from ``[T, tau]`` by the inverse allocation matrix,
   clipped to the motor limits (:class:`l2f_sim.mixer.Mixer`).

Gains are written as natural frequencies squared and damping terms, so they do not
depend on the vehicle mass or inertia (the attitude torque is scaled by ``J``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .mixer import Mixer
from .params import GRAVITY, CrazyflieParams
from .rotations import cross

_C1 = np.array([1, 2, 0])
_C2 = np.array([2, 0, 1])


def _axis_gain(value, name: str) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()
    if not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
        raise ValueError(f"{name} must be finite and >= 0 on every axis, got {value!r}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class ControllerGains:
    """Gains of :class:`CascadedController` (per axis: x, y, z).

    Defaults: position loop natural frequency 2.5 rad/s laterally and 3 rad/s vertically,
    damping ratio about 0.9; attitude loop 20 rad/s (roll, pitch) and 8 rad/s (yaw),
    damping ratio 0.9, well inside the stability limit of a 48 Hz sampled loop
    (``2 zeta w_n dt = 0.75``). The integral is available for mismatched models.
    """

    kp: np.ndarray = field(default_factory=lambda: np.array([6.25, 6.25, 9.0]))
    """Position gain ``w_n^2`` [1/s^2]."""
    kv: np.ndarray = field(default_factory=lambda: np.array([4.5, 4.5, 5.4]))
    """Velocity gain ``2 zeta w_n`` [1/s]."""
    ki: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Integral gain on the position error [1/s^3]; off by default because the simulated
    vehicle matches the controller's model (an integral only adds a slow tail to steps)."""
    integral_limit: np.ndarray = field(default_factory=lambda: np.array([0.5, 0.5, 0.5]))
    """Clamp of the integrated position error [m s] (anti-windup)."""
    k_attitude: np.ndarray = field(default_factory=lambda: np.array([400.0, 400.0, 64.0]))
    """Attitude gain ``K_R = w_n^2`` [1/s^2] (torque ``J K_R e_R``)."""
    k_rate: np.ndarray = field(default_factory=lambda: np.array([36.0, 36.0, 14.4]))
    """Body-rate gain ``K_w = 2 zeta w_n`` [1/s] (torque ``J K_w w``)."""
    max_tilt: float = np.deg2rad(40.0)
    """Largest tilt of the commanded thrust vector from vertical [rad]."""
    min_lift_fraction: float = 0.1
    """Smallest vertical component of the thrust vector, as a fraction of the weight [-]."""

    def __post_init__(self) -> None:
        for name in ("kp", "kv", "ki", "integral_limit", "k_attitude", "k_rate"):
            object.__setattr__(self, name, _axis_gain(getattr(self, name), name))
        if not np.isfinite(self.max_tilt) or not 0.0 < self.max_tilt < np.pi / 2:
            raise ValueError(f"max_tilt must be in (0, pi/2) rad, got {self.max_tilt!r}")
        if not np.isfinite(self.min_lift_fraction) or not 0.0 < self.min_lift_fraction <= 1.0:
            raise ValueError(
                f"min_lift_fraction must be in (0, 1], got {self.min_lift_fraction!r}"
            )


class CascadedController:
    """Position -> attitude -> torque -> motor-speed controller for ``N`` vehicles.

    Parameters
    ----------
    n_vehicles : int
        Fleet size ``N``.
    params : CrazyflieParams
        Vehicle figures (mass, inertia, rotor geometry and limits).
    gains : ControllerGains
        Loop gains.
    gravity : float
        Gravity [m/s^2].
    """

    def __init__(
        self,
        n_vehicles: int,
        params: CrazyflieParams | None = None,
        gains: ControllerGains | None = None,
        gravity: float = GRAVITY,
    ) -> None:
        if int(n_vehicles) < 1:
            raise ValueError(f"n_vehicles must be >= 1, got {n_vehicles!r}")
        self.n = int(n_vehicles)
        self.params = params if params is not None else CrazyflieParams()
        self.gains = gains if gains is not None else ControllerGains()
        self.gravity = float(gravity)
        self.mixer = Mixer(self.params, self.gravity)
        self._inertia = np.array([self.params.ixx, self.params.iyy, self.params.izz])
        self._max_thrust = self.params.max_thrust(self.gravity)
        self._tan_tilt = float(np.tan(self.gains.max_tilt))
        self._weight = self.params.mass * self.gravity
        self._min_lift = self.gains.min_lift_fraction * self._weight
        self._use_integral = bool(np.any(self.gains.ki > 0.0))
        # Torque = -J K_R e_R - J K_w w (+ gyroscopic term), constants folded once.
        self._neg_half_j_kr = -0.5 * self._inertia * self.gains.k_attitude
        self._neg_j_kw = -self._inertia * self.gains.k_rate
        ixx, iyy, izz = self._inertia
        self._gyro = np.array([izz - iyy, ixx - izz, iyy - ixx])
        self._integral = np.zeros((self.n, 3))

    @property
    def integral(self) -> np.ndarray:
        """(N, 3) integrated position error [m s] (a copy)."""
        return self._integral.copy()

    def reset(self, vehicles: np.ndarray | None = None) -> None:
        """Clear the integrators of all vehicles, or of the given vehicle indices."""
        if vehicles is None:
            self._integral[:] = 0.0
        else:
            self._integral[np.asarray(vehicles, dtype=int)] = 0.0

    def compute(
        self,
        positions: np.ndarray,
        velocities: np.ndarray,
        rotations: np.ndarray,
        body_rates: np.ndarray,
        sp_positions: np.ndarray,
        sp_velocities: np.ndarray,
        sp_accelerations: np.ndarray,
        sp_yaws: np.ndarray,
        dt: float,
        sp_jerks: np.ndarray | None = None,
    ) -> np.ndarray:
        """One control tick for the whole fleet.

        Parameters
        ----------
        positions, velocities : (N, 3) arrays
            Measured position [m, ENU] and velocity [m/s, world frame].
        rotations : (N, 3, 3) array
            Body-to-world rotation matrices.
        body_rates : (N, 3) array
            Angular velocity in the body frame [rad/s].
        sp_positions, sp_velocities, sp_accelerations : (N, 3) arrays
            Setpoint position [m], velocity [m/s] and acceleration feed-forward [m/s^2].
        sp_yaws : (N,) array
            Setpoint yaw [rad].
        dt : float
            Control period [s] (integrator step).
        sp_jerks : (N, 3) array, optional
            Jerk feed-forward [m/s^3]: turned into desired body rates (Mellinger and
            Kumar, ICRA 2011), which removes most of the attitude loop's lag. None: zero.

        Returns
        -------
        (N, 4) motor speeds [rpm], clipped to the motor limits.
        """
        g = self.gains
        e_p = sp_positions - positions
        a_des = sp_accelerations + g.kp * e_p + g.kv * (sp_velocities - velocities)
        if self._use_integral:
            self._integral = np.minimum(
                np.maximum(self._integral + e_p * dt, -g.integral_limit), g.integral_limit
            )
            a_des += g.ki * self._integral

        # Thrust vector; keep it pointing up and within the tilt limit (the lateral share
        # is scaled down, so altitude is held when the request is too aggressive).
        f = self.params.mass * a_des
        fz = f[:, 2]  # a view: updated in place
        fz += self._weight
        np.maximum(fz, self._min_lift, out=fz)
        horizontal = np.hypot(f[:, 0], f[:, 1])
        scale = np.minimum(1.0, fz * self._tan_tilt / np.maximum(horizontal, 1e-12))
        f[:, :2] *= scale[:, None]

        # Desired attitude R_d = [b1 b2 b3]: b3 along f, b2 = b3 x (cos yaw, sin yaw, 0),
        # b1 = b2 x b3. Its rows are stored, i.e. R_d^T.
        rd_t = np.empty((self.n, 3, 3))
        b3 = rd_t[:, 2]
        f_norm = np.sqrt(np.einsum("ni,ni->n", f, f))
        np.divide(f, f_norm[:, None], out=b3)
        cy, sy = np.cos(sp_yaws), np.sin(sp_yaws)
        b2 = rd_t[:, 1]
        b2[:, 0] = -b3[:, 2] * sy
        b2[:, 1] = b3[:, 2] * cy
        b2[:, 2] = b3[:, 0] * sy - b3[:, 1] * cy
        b2 /= np.sqrt(np.einsum("ni,ni->n", b2, b2))[:, None]
        cross(b2, b3, out=rd_t[:, 0])

        # Collective thrust along the current body z, and the attitude error on SO(3):
        # e_R = vee(E - E^T) / 2 with E = R_d^T R.
        u = np.empty((self.n, 4))
        np.minimum(
            np.maximum(np.einsum("ni,ni->n", f, rotations[:, :, 2]), 0.0),
            self._max_thrust,
            out=u[:, 0],
        )
        e = rd_t @ rotations
        e_r = np.empty((self.n, 3))  # 2 e_R
        e_r[:, 0] = e[:, 2, 1] - e[:, 1, 2]
        e_r[:, 1] = e[:, 0, 2] - e[:, 2, 0]
        e_r[:, 2] = e[:, 1, 0] - e[:, 0, 1]
        torque = u[:, 1:]
        np.multiply(self._neg_half_j_kr, e_r, out=torque)
        torque += self._neg_j_kw * body_rates
        # Gyroscopic term w x J w for diagonal J: (w_y w_z (Izz - Iyy), ...).
        torque += body_rates[:, _C1] * body_rates[:, _C2] * self._gyro
        if sp_jerks is not None:
            # The thrust direction turns at h = m / |f| (j - (b3 . j) b3); desired rates in
            # the desired frame (-h . b2, h . b1, 0), in the body frame R^T R_d w_d = E^T w_d.
            jerk = np.asarray(sp_jerks, dtype=float)
            h = jerk - np.einsum("ni,ni->n", b3, jerk)[:, None] * b3
            h *= (self.params.mass / f_norm)[:, None]
            w_des = np.zeros((self.n, 3))
            w_des[:, 0] = -np.einsum("ni,ni->n", h, rd_t[:, 1])
            w_des[:, 1] = np.einsum("ni,ni->n", h, rd_t[:, 0])
            torque -= self._neg_j_kw * np.einsum("nji,nj->ni", e, w_des)
        return self.mixer.rpm_from_thrust_torque(u)
