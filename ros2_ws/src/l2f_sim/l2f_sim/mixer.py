"""Motor mixer of the X quadrotor: collective thrust and body torques <-> rotor speeds."""

from __future__ import annotations

import numpy as np

from .params import GRAVITY, CrazyflieParams


class Mixer:
    """Inverts :attr:`CrazyflieParams.allocation_matrix` for fleets, with motor limits.

    Parameters
    ----------
    params : CrazyflieParams
        Vehicle figures (rotor geometry, ``kf``, ``km``, speed limits).
    gravity : float
        Gravity [m/s^2]; the speed limit follows from the thrust-to-weight ratio.
    """

    def __init__(self, params: CrazyflieParams, gravity: float = GRAVITY) -> None:
        self.params = params
        self.allocation = params.allocation_matrix
        self._inverse_t = np.linalg.inv(self.allocation).T
        self.min_rpm = params.min_rpm
        self.max_rpm = params.max_rpm(gravity)
        self._w2_min = self.min_rpm**2
        self._w2_max = self.max_rpm**2

    def rpm_from_wrench(self, thrust: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """Motor speeds that produce a wrench, clipped to the motor limits.

        Parameters
        ----------
        thrust : (N,) collective thrust along body z [N].
        torque : (N, 3) body torques [N m].

        Returns
        -------
        (N, 4) motor speeds [rpm], each in ``[min_rpm, max_rpm]``. Per-motor clipping:
        a saturated command loses part of its wrench rather than being rescaled.
        """
        return self.rpm_from_thrust_torque(np.column_stack([thrust, torque]))

    def rpm_from_thrust_torque(self, u: np.ndarray) -> np.ndarray:
        """Same as :meth:`rpm_from_wrench` with ``u = [T, tau_x, tau_y, tau_z]``, (N, 4)."""
        w2 = np.minimum(np.maximum(u @ self._inverse_t, self._w2_min), self._w2_max)
        return np.sqrt(w2)

    def wrench_from_rpm(self, rpm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Collective thrust (N,) [N] and body torques (N, 3) [N m] of speeds (N, 4) [rpm]."""
        u = (np.asarray(rpm, dtype=float) ** 2) @ self.allocation.T
        return u[:, 0], u[:, 1:]
