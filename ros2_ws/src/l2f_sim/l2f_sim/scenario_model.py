"""The parsed scenario: vehicles, timing, simulator rates and the scenario itself.

Built by :func:`l2f_sim.scenario_parse.parse_scenario`; every value here is validated. No
rclpy here.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from l2f_sim.scenario_deconfliction import Deconfliction


@dataclass(frozen=True)
class VehicleSpec:
    """One vehicle: id and initial state.

    Attributes
    ----------
    uas_id : int
        Vehicle id (> 0), the ``<id>`` of ``/uas_<id>``.
    position : tuple of 3 floats
        Spawn position of the centre of mass [m, ENU].
    velocity : tuple of 3 floats
        Initial velocity [m/s] (the planner's initial state; the vehicle spawns at rest).
    yaw : float
        Spawn yaw [rad].
    ca_mpc_parameters : tuple of (name, value) pairs
        Parameters of this vehicle's CA-MPC and broadcast nodes that differ from the
        fleet's (its own ``deconfliction`` settings in the file); empty: the fleet's.
    """

    uas_id: int
    position: tuple[float, float, float]
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw: float = 0.0
    ca_mpc_parameters: tuple[tuple[str, object], ...] = ()


@dataclass(frozen=True)
class Timing:
    """Run timing [s of simulated time], and the simulator's pace.

    Attributes
    ----------
    start_delay_s : float
        Step 0 of every plan is flown this long after the simulated clock starts.
    settle_s : float
        The run ends this long after the last plan step.
    real_time_factor : float
        Simulated seconds per wall second; 0 runs as fast as the nodes keep up.
    """

    start_delay_s: float = 1.0
    settle_s: float = 1.0
    real_time_factor: float = 1.0


@dataclass(frozen=True)
class SimRates:
    """Simulator rates [Hz]: PyBullet step, low-level control, odometry, /clock.

    ``setpoint_hold`` is :class:`l2f_sim.config.SetpointHold`'s value: ``zero_order``
    (faithful, the default) or ``extrapolate`` (the improvement); ``estimate_jerk`` adds a
    jerk feed-forward differenced from consecutive setpoints (smooth streams only);
    ``follow_intended`` (an improvement, off by default) flies a vehicle whose setpoint is a
    period overdue on its CA-MPC node's newest intended look-ahead (the simulator node's
    ``follow_intended``); ``track_intended`` (an improvement, off by default) flies every
    vehicle on it, its horizontal acceleration ``lateral_lead_s`` ahead (None: the
    controller's attitude lag; :attr:`l2f_sim.config.SimConfig.lateral_lead_s`).
    """

    physics_hz: int = 240
    control_hz: int = 48
    odom_rate_hz: int = 40
    setpoint_hold: str = "zero_order"
    estimate_jerk: bool = False
    clock_rate_hz: int = 10
    follow_intended: bool = False
    track_intended: bool = False
    lateral_lead_s: float | None = None


@dataclass(frozen=True)
class Scenario:
    """A parsed, validated scenario.

    Exactly one of ``mission_path``, ``mission_document`` (a generated mission) and
    ``plan_path`` is set.

    Attributes
    ----------
    name : str
    description : str
    source : Path or None
        The scenario file.
    mission_path : Path or None
        Mission YAML (the planner's format).
    mission_document : dict or None
        A generated mission document (same format, already a mapping).
    plan_path : Path or None
        A plan file (``.npz``, the plan-file contract) flown as it is.
    delta : float
        Pairwise separation [m], inf-norm.
    vehicles : tuple of VehicleSpec
        In the mission's (or plan's) order.
    deconfliction : Deconfliction
    timing : Timing
    rates : SimRates
    parameters : dict
        The parameter values substituted into the file.
    """

    name: str
    description: str
    source: Path | None
    mission_path: Path | None
    mission_document: dict | None
    plan_path: Path | None
    delta: float
    vehicles: tuple[VehicleSpec, ...]
    deconfliction: Deconfliction = field(default_factory=Deconfliction)
    timing: Timing = field(default_factory=Timing)
    rates: SimRates = field(default_factory=SimRates)
    parameters: dict = field(default_factory=dict)

    @property
    def uas_ids(self) -> list[int]:
        """Vehicle ids, in order."""
        return [v.uas_id for v in self.vehicles]

    @property
    def initial_positions(self) -> np.ndarray:
        """(U, 3) spawn positions [m, ENU]."""
        return np.array([v.position for v in self.vehicles], dtype=float)

    def vehicle_ca_mpc_parameters(self) -> dict[int, dict]:
        """UAS id -> the CA-MPC node parameters it has over the fleet's (its own settings)."""
        return {v.uas_id: dict(v.ca_mpc_parameters) for v in self.vehicles if v.ca_mpc_parameters}

    def mission(self):
        """The :class:`l2f_planner.mission.Mission` with the vehicles' initial positions.

        ``None`` when the scenario flies a plan file.
        """
        from l2f_planner.mission import load_mission, parse_mission

        if self.plan_path is not None:
            return None
        if self.mission_path is not None:
            mission = load_mission(self.mission_path)
        else:
            mission = parse_mission(copy.deepcopy(self.mission_document), name=self.name)
        ids = [int(i) for i in mission.uas_ids]
        order = [ids.index(v.uas_id) for v in self.vehicles]
        if order != list(range(len(ids))):
            raise ValueError(f"vehicles: ids {self.uas_ids} must list the mission's {ids}")
        return mission.with_initial_positions(self.initial_positions)

    def mission_document_or_file(self) -> dict:
        """The mission as a mapping (read from the file when the scenario names one)."""
        if self.mission_document is not None:
            return copy.deepcopy(self.mission_document)
        if self.mission_path is None:
            raise ValueError(f"scenario {self.name}: flies a plan file, it has no mission")
        return yaml.safe_load(self.mission_path.read_text())
