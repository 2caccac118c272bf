"""Configuration of a simulated fleet: physics and control rates, force model, effects."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from .params import GRAVITY


class ForceModel(enum.Enum):
    """How rotor thrusts reach PyBullet each physics step."""

    PER_ROTOR = "per_rotor"
    """Faithful: four thrusts ``kf w_i^2`` along body z applied at the rotor positions plus
    the summed rotor reaction torque about body z (five PyBullet calls per vehicle)."""
    NET_WRENCH = "net_wrench"
    """Equivalent rigid-body wrench: the four thrusts summed into one force at the centre of
    mass and their moments added to the reaction torque (two PyBullet calls per vehicle).
    Identical dynamics for a rigid body (tested against PER_ROTOR), fewer Python calls."""


class SetpointHold(enum.Enum):
    """What the low-level controller tracks between two setpoints."""

    ZERO_ORDER = "zero_order"
    """Faithful: the last setpoint as sent (position, velocity, acceleration held)."""
    EXTRAPOLATE = "extrapolate"
    """Improvement: the last setpoint propagated at constant acceleration,
    ``p + v tau + a tau^2 / 2``, ``v + a tau``, for the time ``tau`` since it arrived
    (at constant jerk when a jerk is held), up to ``SimConfig.extrapolation_horizon_s``;
    past that, held at rest there (a lost stream stops the vehicle instead of flying it
    away)."""


@dataclass(frozen=True)
class AeroEffects:
    """Optional aerodynamic effects (all off by default, as in a plain rigid-body model).

    Coefficients live in :class:`l2f_sim.params.CrazyflieParams`; models in
    :mod:`l2f_sim.aero`. Any effect on makes the world read every vehicle's state at
    every physics step (slower).
    """

    drag: bool = False
    """Rotor-induced drag, opposing the body-frame velocity."""
    ground_effect: bool = False
    """Extra thrust of each rotor close to the ground plane."""
    downwash: bool = False
    """Downward push on a vehicle flying under another one."""

    @property
    def any(self) -> bool:
        """True if at least one effect is on."""
        return self.drag or self.ground_effect or self.downwash


@dataclass(frozen=True)
class SimConfig:
    """Rates and switches of :class:`l2f_sim.world.FleetWorld`.

    Raises ``ValueError`` when the physics rate is below 240 Hz or the control rate does
    not divide it.
    """

    physics_hz: int = 240
    """PyBullet fixed step rate [Hz], >= 240."""
    control_hz: int = 48
    """Low-level controller rate [Hz]; must divide ``physics_hz``."""
    gravity: float = GRAVITY
    """Gravity magnitude [m/s^2], along world -z."""
    ground_plane: bool = True
    """Add a static ground plane at z = 0."""
    force_model: ForceModel = ForceModel.PER_ROTOR
    """How the rotor forces are handed to PyBullet."""
    effects: AeroEffects = field(default_factory=AeroEffects)
    """Optional aerodynamic effects."""
    setpoint_hold: SetpointHold = SetpointHold.ZERO_ORDER
    """What the controller tracks between setpoints."""
    extrapolation_horizon_s: float = 0.25
    """Longest extrapolation of a setpoint under ``SetpointHold.EXTRAPOLATE`` [s]; also the
    longest gap across which ``estimate_jerk`` differences two setpoints."""
    estimate_jerk: bool = False
    """Improvement: when setpoints come without jerk, estimate the jerk feed-forward as the
    backward difference of consecutive accelerations (the message carries none)."""
    lateral_lead_s: float | None = None
    """Improvement, for vehicles that follow a trajectory
    (:meth:`l2f_sim.world.FleetWorld.set_trajectory`): their horizontal acceleration
    feed-forward is the trajectory's this long ahead [s], because the attitude loop turns
    the thrust vector about ``K_w / K_R`` late (a second-order loop's delay
    ``2 zeta / w_n``); vertical thrust acts at once. None: the controller's
    ``k_rate / k_attitude`` of roll (0.09 s with the default gains); 0: none."""

    def __post_init__(self) -> None:
        for name in ("physics_hz", "control_hz"):
            value = getattr(self, name)
            if isinstance(value, bool) or not float(value).is_integer() or value <= 0:
                raise ValueError(f"{name} must be a positive integer [Hz], got {value!r}")
            object.__setattr__(self, name, int(value))
        if self.physics_hz < 240:
            raise ValueError(f"physics_hz must be >= 240, got {self.physics_hz!r}")
        if self.physics_hz % self.control_hz != 0:
            raise ValueError(
                f"control_hz {self.control_hz!r} must divide physics_hz {self.physics_hz!r}"
            )
        if not np.isfinite(self.gravity) or self.gravity <= 0.0:
            raise ValueError(f"gravity must be finite and > 0, got {self.gravity!r}")
        if not isinstance(self.force_model, ForceModel):
            raise ValueError(f"force_model must be a ForceModel, got {self.force_model!r}")
        if not isinstance(self.setpoint_hold, SetpointHold):
            raise ValueError(f"setpoint_hold must be a SetpointHold, got {self.setpoint_hold!r}")
        h = self.extrapolation_horizon_s
        if not np.isfinite(h) or h < 0.0:
            raise ValueError(f"extrapolation_horizon_s must be finite and >= 0, got {h!r}")
        lead = self.lateral_lead_s
        if lead is not None and (
            isinstance(lead, bool) or not np.isfinite(lead) or not 0.0 <= lead <= 1.0
        ):
            raise ValueError(f"lateral_lead_s must be None or in [0, 1] s, got {lead!r}")

    @property
    def physics_dt(self) -> float:
        """Physics step [s]."""
        return 1.0 / self.physics_hz

    @property
    def control_dt(self) -> float:
        """Control period [s]."""
        return 1.0 / self.control_hz

    @property
    def steps_per_control(self) -> int:
        """Physics steps per control tick."""
        return self.physics_hz // self.control_hz
