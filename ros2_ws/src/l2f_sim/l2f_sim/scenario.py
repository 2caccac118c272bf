"""Scenario files: which vehicles fly which missions, with or without deconfliction.

A scenario (YAML, documented in ``scenarios/README.md``) names the mission (the planner's
mission format, a plan file, or a mission generator), the vehicles' ids and initial states,
the separation ``delta``, the deconfliction settings and the simulator's rates and timing.
:func:`load_scenario` parses and validates it; every invalid entry raises ``ValueError``
naming its path (``vehicles[1].initial.position``, ``deconfliction.policy``, ...).
Parameters (``parameters: {n: 4}``) are substituted wherever a value is the string
``${name}``, and can be overridden from the command line (``--set n=8``).

No rclpy here: ``./l2f sim`` and the tests use it before any node runs.
"""

from __future__ import annotations

import copy
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import yaml

from l2f_sim.params import CrazyflieParams

SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"
"""Shipped scenarios in the source tree (the installed copy is under share/l2f_sim)."""

POLICIES = ("greedy", "random", "milp", "lstm")
"""Conflict-resolution policies a scenario may name."""

SCORINGS = ("flown", "lp")
"""``deconfliction.candidate_scoring`` values (ProtocolConfig.candidate_scoring)."""

OTHERS_RULES = ("nearest", "violated")
"""``deconfliction.others_rule`` values (ProtocolConfig.others_rule)."""

HOLDS = ("zero_order", "extrapolate")
"""What the controller tracks between setpoints (:class:`l2f_sim.config.SetpointHold`)."""

GENERATORS = ("circle_swap",)
"""Mission generators of :mod:`l2f_planner.generators` a scenario may name."""

_TOP_KEYS = {
    "name",
    "description",
    "parameters",
    "mission",
    "plan",
    "generator",
    "delta",
    "vehicles",
    "deconfliction",
    "timing",
    "sim",
}
_DECONFLICTION_KEYS = {
    "enabled",
    "policy",
    "separation_margin",
    "tube_margin",
    "smooth_inputs",
    "input_rate_weight",
    "segment_separation",
    "avoid_others",
    "candidate_search",
    "terminal_margin",
    "candidate_scoring",
    "others_weight_low",
    "others_weight_high",
    "others_rule",
    "adopt_when_clear",
    "search_alone_first",
    "repeat_proposal",
    "follow_late_proposal",
    "high_acts_after_s",
    "comm_range",
}
# A vehicle's own settings: its CA-MPC and broadcast nodes' (the service is the fleet's).
_VEHICLE_DECONFLICTION_KEYS = _DECONFLICTION_KEYS - {"enabled", "policy"}
_PARAM_RE = re.compile(r"^\$\{([A-Za-z_][A-Za-z0-9_]*)\}$")


def _err(path: str, msg: str) -> ValueError:
    return ValueError(f"{path}: {msg}")


def _mapping(value, path: str, allowed: set[str]) -> dict:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise _err(path, f"must be a mapping, got {value!r}")
    unknown = sorted(set(map(str, value)) - allowed)
    if unknown:
        raise _err(path, f"unknown key {unknown[0]!r} (known: {', '.join(sorted(allowed))})")
    return dict(value)


def _number(value, path: str, *, positive=False, nonneg=False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _err(path, f"must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise _err(path, f"must be finite, got {value!r}")
    if positive and v <= 0.0:
        raise _err(path, f"must be > 0, got {value!r}")
    if nonneg and v < 0.0:
        raise _err(path, f"must be >= 0, got {value!r}")
    return v


def _integer(value, path: str, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise _err(path, f"must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _triple(value, path: str) -> tuple[float, float, float]:
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise _err(path, f"must be a list of 3 numbers, got {value!r}")
    return tuple(_number(v, f"{path}[{i}]") for i, v in enumerate(value))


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
class Deconfliction:
    """Deconfliction settings (``deconfliction:`` of a scenario).

    Attributes
    ----------
    enabled : bool
        CA-MPC nodes fly the vehicles (else plan followers).
    policy : str
        Conflict-resolution policy of the service.
    separation_margin : float
        The CA-MPC nodes resolve against ``delta + separation_margin`` [m]: the tracking
        error budget of both vehicles (0: the paper, which flies its trajectories exactly).
    tube_margin : float
        The CA-MPC tubes are shrunk by this [m], the tracking budget of one vehicle.
    smooth_inputs : bool
        The CA-MPC's secondary objective (inputs close to the plan's, same slack optimum;
        off: the paper's LP, whose inputs jump between the bounds every step).
    input_rate_weight : float
        With ``smooth_inputs``, also ``w sum_k |u_{k+1} - u_k|_1`` (0: off).
    segment_separation : bool
        Separation between the samples too (off: the paper's sampled constraints, under
        which two vehicles can swap sides within one step, through each other).
    avoid_others : int
        Each CA-MPC of an exchange also keeps apart from this many further nearby UAS
        (0: the paper's pairwise CA-MPC).
    candidate_search : int
        When the policy's decisions leave slack, the lower-priority UAS tries up to this
        many other decision sequences on an emulated exchange and proposes the best (0:
        the paper, the policy's decisions only).
    terminal_margin : float
        Each CA-MPC ends its revision this far inside the tube, its velocity within this
        per second of the plan's [m], so that the return to the plan is gentle (0: the
        paper, no terminal constraint).
    candidate_scoring : str
        ``flown`` (every candidate solved with the smooth CA-MPC) or ``lp`` (candidates
        scored with the paper's LP, the chosen one solved smooth: less CPU); see
        :attr:`l2f_deconflict.protocol.ProtocolConfig.candidate_scoring`.
    others_weight_low, others_weight_high : float
        With ``avoid_others``, the weight of a further UAS' slack against the conflict
        peer's in CA-MPC_1 and CA-MPC_2
        (:attr:`l2f_deconflict.protocol.ProtocolConfig.others_weight_low`); None: the
        CA-MPC node's default.
    others_rule : str or None
        With ``avoid_others``, which further UAS each CA-MPC keeps apart from: ``nearest``
        (the nearest, in every solve) or ``violated`` (those its revision comes within
        delta of, added solve after solve); see
        :attr:`l2f_deconflict.protocol.ProtocolConfig.others_rule`. None: the CA-MPC
        node's default.
    adopt_when_clear : bool or None
        The low adopts a zero-slack CA-MPC_1 revision at once (its proposal a notice)
        (:attr:`l2f_deconflict.protocol.ProtocolConfig.adopt_when_clear`). None: the
        CA-MPC node's default.
    search_alone_first : bool or None
        The candidate search screens for a CA-MPC_1 that separates alone before it solves
        emulated exchanges
        (:attr:`l2f_deconflict.protocol.ProtocolConfig.search_alone_first`). None: the
        CA-MPC node's default.
    repeat_proposal, follow_late_proposal : bool or None
        For lossy and slow links: an unanswered proposal sent again each cycle; a
        proposal that reaches the high after its ``apply_at`` followed
        (:attr:`l2f_deconflict.protocol.ProtocolConfig.repeat_proposal`). None: the
        CA-MPC node's default (off).
    high_acts_after_s : float or None
        A high resolves alone a conflict its lower-priority peer has left unanswered this
        long [s] (:attr:`l2f_deconflict.protocol.ProtocolConfig.high_acts_after_s`);
        None: the CA-MPC node's default (0, never).
    comm_range : float or None
        Peers farther than this at the look-ahead window's start are not checked for
        conflicts [m, inf-norm] (the CA-MPC and broadcast nodes' ``comm_range``); None:
        the nodes' default (10 m). Set per vehicle it models a shorter radio.
    """

    enabled: bool = True
    policy: str = "greedy"
    separation_margin: float = 0.0
    tube_margin: float = 0.0
    smooth_inputs: bool = False
    input_rate_weight: float = 0.0
    segment_separation: bool = False
    avoid_others: int = 0
    candidate_search: int = 0
    terminal_margin: float = 0.0
    candidate_scoring: str = "flown"
    others_weight_low: float | None = None
    others_weight_high: float | None = None
    others_rule: str | None = None
    adopt_when_clear: bool | None = None
    search_alone_first: bool | None = None
    repeat_proposal: bool | None = None
    follow_late_proposal: bool | None = None
    high_acts_after_s: float | None = None
    comm_range: float | None = None

    def ca_mpc_parameters(self) -> dict:
        """The CA-MPC node parameters these settings stand for."""
        params = {
            "separation_margin": float(self.separation_margin),
            "tube_margin": float(self.tube_margin),
            "smooth_inputs": bool(self.smooth_inputs),
            "input_rate_weight": float(self.input_rate_weight),
            "segment_separation": bool(self.segment_separation),
            "avoid_others": int(self.avoid_others),
            "candidate_search": int(self.candidate_search),
            "terminal_margin": float(self.terminal_margin),
            "candidate_scoring": str(self.candidate_scoring),
        }
        # Unset (None): the node's own default applies.
        optional = {
            "others_weight_low": float,
            "others_weight_high": float,
            "others_rule": str,
            "adopt_when_clear": bool,
            "search_alone_first": bool,
            "repeat_proposal": bool,
            "follow_late_proposal": bool,
            "high_acts_after_s": float,
            "comm_range": float,
        }
        for key, cast in optional.items():
            if (value := getattr(self, key)) is not None:
                params[key] = cast(value)
        return params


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


def _substitute(node, values: dict, path: str):
    """Replace every ``${name}`` string by ``values[name]`` (recursively)."""
    if isinstance(node, str):
        m = _PARAM_RE.match(node)
        if m is None:
            return node
        if m.group(1) not in values:
            raise _err(path, f"unknown parameter {m.group(1)!r} (known: {sorted(values)})")
        return values[m.group(1)]
    if isinstance(node, Mapping):
        return {
            k: _substitute(v, values, f"{path}.{k}" if path else str(k)) for k, v in node.items()
        }
    if isinstance(node, list):
        return [_substitute(v, values, f"{path}[{i}]") for i, v in enumerate(node)]
    return node


def parse_override(text: str) -> tuple[str, object]:
    """``name=value`` of ``--set`` -> (name, value parsed as YAML scalar)."""
    if "=" not in text:
        raise ValueError(f"--set {text!r}: expected name=value")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key:
        raise ValueError(f"--set {text!r}: empty name")
    return key, yaml.safe_load(raw) if raw.strip() else ""


def _resolve_file(value, path: str, base: Path, kind: str) -> Path:
    """A mission/plan reference: a path (relative to the scenario) or a shipped name."""
    if not isinstance(value, str) or not value:
        what = "a file path or a shipped mission name" if kind == "mission" else "a file path"
        hint = f" (the shipped {kind}_file scenario takes it as --set {kind}=PATH)"
        raise _err(path, f"must be {what}, got {value!r}{hint if not value else ''}")
    candidates = [base / value, Path(value)]
    if kind == "mission" and "/" not in value:
        candidates += [d / f"{value}.yaml" for d in _mission_dirs()]
    for c in candidates:
        if c.is_file():
            return c.resolve()
    raise _err(path, f"{kind} file {value!r} not found (looked in {base} and the shipped ones)")


def _mission_dirs() -> list[Path]:
    """Where the planner's shipped missions live (source tree, then the install)."""
    from l2f_planner.mission import shipped_mission_dirs

    return shipped_mission_dirs()


def _generated_document(spec, path: str) -> dict:
    from l2f_planner.generators import circle_swap_document

    spec = _mapping(
        spec,
        path,
        {
            "name",
            "n",
            "radius",
            "altitude",
            "duration",
            "dt",
            "goal_half_width",
            "pillar_half_width",
            "delta",
        },
    )
    name = spec.pop("name", None)
    if name not in GENERATORS:
        raise _err(f"{path}.name", f"unknown generator {name!r} (known: {', '.join(GENERATORS)})")
    n = _integer(spec.pop("n", 4), f"{path}.n", minimum=1)
    kwargs = {k: _number(v, f"{path}.{k}", positive=True) for k, v in spec.items()}
    try:
        return circle_swap_document(n, **kwargs)
    except ValueError as exc:
        raise _err(path, str(exc)) from None


def _vehicles(raw, path: str, defaults: list[VehicleSpec]) -> list[VehicleSpec]:
    """Vehicles of the file, completed from the mission's (or plan's) ``defaults``."""
    if raw is None:
        return defaults
    if not isinstance(raw, list) or not raw:
        raise _err(path, f"must be a non-empty list, got {raw!r}")
    known = {v.uas_id: v for v in defaults}
    out: list[VehicleSpec] = []
    seen: dict[int, int] = {}
    for j, spec in enumerate(raw):
        vpath = f"{path}[{j}]"
        spec = _mapping(spec, vpath, {"id", "initial", "deconfliction"})
        if "id" not in spec:
            raise _err(vpath, "missing key 'id'")
        uid = _integer(spec["id"], f"{vpath}.id")
        if uid in seen:
            raise _err(f"{vpath}.id", f"duplicate id {uid} (also {path}[{seen[uid]}])")
        seen[uid] = j
        if known and uid not in known:
            raise _err(f"{vpath}.id", f"id {uid} is not in the mission (has {sorted(known)})")
        base = known.get(uid, VehicleSpec(uid, (0.0, 0.0, 0.0)))
        init = _mapping(spec.get("initial"), f"{vpath}.initial", {"position", "velocity", "yaw"})
        pos = (
            _triple(init["position"], f"{vpath}.initial.position")
            if "position" in init
            else base.position
        )
        vel = (
            _triple(init["velocity"], f"{vpath}.initial.velocity")
            if "velocity" in init
            else base.velocity
        )
        yaw = _number(init.get("yaw", base.yaw), f"{vpath}.initial.yaw")
        out.append(VehicleSpec(uid, pos, vel, yaw))
    if known and sorted(seen) != sorted(known):
        missing = sorted(set(known) - set(seen))
        raise _err(path, f"the mission's vehicle(s) {missing} are missing")
    order = [v.uas_id for v in defaults]
    return sorted(out, key=lambda v: order.index(v.uas_id)) if order else out


def check_spawn(vehicles, path: str = "vehicles", params: CrazyflieParams | None = None) -> None:
    """Raise ``ValueError`` naming the entry when a vehicle spawns inside another or the ground.

    Collision bodies are upright cylinders (radius, height of ``params``), as in
    :class:`l2f_sim.world.FleetWorld`.
    """
    prm = params if params is not None else CrazyflieParams()
    pos = np.array([v.position for v in vehicles], dtype=float).reshape(-1, 3)
    for j in range(pos.shape[0]):
        if pos[j, 2] < 0.5 * prm.collision_height:
            raise _err(
                f"{path}[{j}].initial.position",
                f"uas {vehicles[j].uas_id} at {pos[j].tolist()} is below the ground "
                f"(z >= {0.5 * prm.collision_height} m)",
            )
        for i in range(j):
            dxy = math.hypot(*(pos[j, :2] - pos[i, :2]))
            dz = abs(pos[j, 2] - pos[i, 2])
            if dxy < 2.0 * prm.collision_radius and dz < prm.collision_height:
                raise _err(
                    f"{path}[{j}].initial.position",
                    f"uas {vehicles[j].uas_id} at {pos[j].tolist()} spawns inside "
                    f"{path}[{i}] (uas {vehicles[i].uas_id} at {pos[i].tolist()})",
                )


def _deconfliction(dec: dict, path: str) -> Deconfliction:
    """The ``deconfliction`` settings of a mapping already checked against its keys.

    ``path`` names the mapping in errors (``deconfliction``, ``vehicles[0].deconfliction``).
    """
    flags = ("smooth_inputs", "segment_separation")
    for key, default in (("enabled", True), *((f, False) for f in flags)):
        if not isinstance(dec.get(key, default), bool):
            raise _err(f"{path}.{key}", f"must be true or false, got {dec[key]!r}")
    margins = {
        k: _number(dec.get(k, 0.0), f"{path}.{k}", nonneg=True)
        for k in ("separation_margin", "tube_margin", "input_rate_weight", "terminal_margin")
    }
    scoring = dec.get("candidate_scoring", "flown")
    if scoring not in SCORINGS:
        raise _err(f"{path}.candidate_scoring", f"must be lp or flown, got {scoring!r}")
    switches = {  # None: unset
        k: dec.get(k)
        for k in (
            "adopt_when_clear",
            "search_alone_first",
            "repeat_proposal",
            "follow_late_proposal",
        )
    }
    for key, value in switches.items():
        if value is not None and not isinstance(value, bool):
            raise _err(f"{path}.{key}", f"must be true or false, got {value!r}")
    others_rule = dec.get("others_rule")
    if others_rule is not None and others_rule not in OTHERS_RULES:
        raise _err(
            f"{path}.others_rule",
            f"must be one of {', '.join(OTHERS_RULES)}, got {others_rule!r}",
        )
    policy = dec.get("policy", "greedy")
    if policy not in POLICIES:
        raise _err(f"{path}.policy", f"unknown policy {policy!r} (known: {', '.join(POLICIES)})")

    def optional_number(key: str, **sign) -> float | None:
        return None if dec.get(key) is None else _number(dec[key], f"{path}.{key}", **sign)

    return Deconfliction(
        dec.get("enabled", True),
        policy,
        **{f: dec.get(f, False) for f in flags},
        **margins,
        avoid_others=_integer(dec.get("avoid_others", 0), f"{path}.avoid_others", 0),
        candidate_search=_integer(dec.get("candidate_search", 0), f"{path}.candidate_search", 0),
        candidate_scoring=scoring,
        others_weight_low=optional_number("others_weight_low", positive=True),
        others_weight_high=optional_number("others_weight_high", positive=True),
        high_acts_after_s=optional_number("high_acts_after_s", nonneg=True),
        comm_range=optional_number("comm_range", positive=True),
        others_rule=others_rule,
        **switches,
    )


def _vehicle_parameters(
    vehicles: list[VehicleSpec], raw, fleet: dict, deconfliction: Deconfliction
) -> list[VehicleSpec]:
    """``vehicles`` with the CA-MPC parameters their own ``deconfliction`` changes.

    ``raw``: the file's ``vehicles`` list (None: no vehicle has settings of its own);
    ``fleet``: the file's ``deconfliction`` mapping, which each vehicle's keys override.
    """
    if raw is None:
        return vehicles
    shared = deconfliction.ca_mpc_parameters()
    by_id = {}
    for j, spec in enumerate(raw):
        path = f"vehicles[{j}].deconfliction"
        own = _mapping(spec.get("deconfliction"), path, _VEHICLE_DECONFLICTION_KEYS)
        if own:
            params = _deconfliction({**fleet, **own}, path).ca_mpc_parameters()
            by_id[int(spec["id"])] = tuple(
                (k, v) for k, v in params.items() if k not in shared or shared[k] != v
            )
    return [replace(v, ca_mpc_parameters=by_id.get(v.uas_id, ())) for v in vehicles]


def parse_scenario(
    data, *, name: str = "scenario", base_dir: Path | str = ".", overrides: dict | None = None
) -> Scenario:
    """Validate a scenario mapping (the YAML document).

    Parameters
    ----------
    data : dict
        The document, see ``scenarios/README.md``.
    name : str
        Default name when the document has none.
    base_dir : path
        Folder that relative mission / plan paths are resolved against.
    overrides : dict, optional
        Parameter values replacing the file's ``parameters`` defaults (``--set``).

    Raises
    ------
    ValueError
        Naming the offending entry's path.
    """
    base = Path(base_dir)
    top = _mapping(data, "scenario", _TOP_KEYS)
    raw_params = top.pop("parameters", None) or {}
    if not isinstance(raw_params, Mapping):
        raise _err("parameters", f"must be a mapping of name: value, got {raw_params!r}")
    params = {}
    for key, value in raw_params.items():
        if not isinstance(value, bool | int | float | str):
            raise _err(f"parameters.{key}", f"must be a scalar, got {value!r}")
        params[str(key)] = value
    for key, value in (overrides or {}).items():
        if key not in params:
            raise _err(f"--set {key}", f"unknown parameter (scenario has: {sorted(params)})")
        params[key] = value
    top = _substitute(top, params, "")

    sources = [k for k in ("mission", "plan", "generator") if k in top]
    if len(sources) != 1:
        raise _err("scenario", f"needs exactly one of mission, plan, generator; got {sources}")
    mission_path = plan_path = document = None
    defaults: list[VehicleSpec] = []
    mission_delta = None
    if "plan" in top:
        from l2f_planner.plan_file import plan_mission_document, read_plan

        plan_path = _resolve_file(top["plan"], "plan", base, "plan")
        try:
            plan = read_plan(plan_path)
            plan_mission_document(plan)  # the mission it keeps, if any, scores the flight
        except (OSError, ValueError) as exc:
            raise _err("plan", f"{plan_path}: {exc}") from None
        defaults = [
            VehicleSpec(
                int(i),
                tuple(map(float, plan.positions[j, 0])),
                tuple(map(float, plan.velocities[j, 0])),
            )
            for j, i in enumerate(plan.uas_ids)
        ]
        if "delta" in plan.extra:
            mission_delta = float(plan.extra["delta"])
    else:
        from l2f_planner.mission import load_mission, parse_mission

        if "mission" in top:
            mission_path = _resolve_file(top["mission"], "mission", base, "mission")
            try:
                mission = load_mission(mission_path)
            except ValueError as exc:
                raise _err("mission", f"{mission_path}: {exc}") from None
        else:
            document = _generated_document(top["generator"], "generator")
            mission = parse_mission(copy.deepcopy(document), name=document["name"])
        defaults = [VehicleSpec(u.uas_id, u.position0, u.velocity0) for u in mission.uas]
        mission_delta = mission.delta

    vehicles = _vehicles(top.get("vehicles"), "vehicles", defaults)
    if plan_path is not None:
        for j, (v, d) in enumerate(zip(vehicles, defaults)):
            gap = max(abs(a - b) for a, b in zip(v.position, d.position))
            if gap > 0.05:
                raise _err(
                    f"vehicles[{j}].initial.position",
                    f"{list(v.position)} is {gap:.3f} m from the plan's first position "
                    f"{list(d.position)} (> 0.05 m)",
                )
    check_spawn(vehicles)

    delta = _number(
        top.get("delta", mission_delta if mission_delta else 0.1), "delta", positive=True
    )
    fleet = _mapping(top.get("deconfliction"), "deconfliction", _DECONFLICTION_KEYS)
    deconfliction = _deconfliction(fleet, "deconfliction")
    vehicles = _vehicle_parameters(vehicles, top.get("vehicles"), fleet, deconfliction)
    tim = _mapping(top.get("timing"), "timing", {"start_delay_s", "settle_s", "real_time_factor"})
    d = Timing()
    timing = Timing(
        _number(tim.get("start_delay_s", d.start_delay_s), "timing.start_delay_s", nonneg=True),
        _number(tim.get("settle_s", d.settle_s), "timing.settle_s", nonneg=True),
        _number(
            tim.get("real_time_factor", d.real_time_factor), "timing.real_time_factor", nonneg=True
        ),
    )
    sim = _mapping(
        top.get("sim"),
        "sim",
        {
            "physics_hz",
            "control_hz",
            "odom_rate_hz",
            "clock_rate_hz",
            "setpoint_hold",
            "estimate_jerk",
            "follow_intended",
            "track_intended",
            "lateral_lead_s",
        },
    )
    r = SimRates()
    hold = sim.get("setpoint_hold", r.setpoint_hold)
    if hold not in HOLDS:
        raise _err("sim.setpoint_hold", f"unknown hold {hold!r} (known: {', '.join(HOLDS)})")
    jerk = sim.get("estimate_jerk", r.estimate_jerk)
    if not isinstance(jerk, bool):
        raise _err("sim.estimate_jerk", f"must be true or false, got {jerk!r}")
    follow = sim.get("follow_intended", r.follow_intended)
    if not isinstance(follow, bool):
        raise _err("sim.follow_intended", f"must be true or false, got {follow!r}")
    track = sim.get("track_intended", r.track_intended)
    if not isinstance(track, bool):
        raise _err("sim.track_intended", f"must be true or false, got {track!r}")
    lead = sim.get("lateral_lead_s", r.lateral_lead_s)
    if lead is not None:
        lead = _number(lead, "sim.lateral_lead_s", nonneg=True)
        if lead > 1.0:
            raise _err("sim.lateral_lead_s", f"must be <= 1 s, got {lead}")
    rates = SimRates(
        *(
            _integer(sim.get(k, getattr(r, k)), f"sim.{k}")
            for k in ("physics_hz", "control_hz", "odom_rate_hz")
        ),
        hold,
        jerk,
        _integer(sim.get("clock_rate_hz", r.clock_rate_hz), "sim.clock_rate_hz"),
        follow,
        track,
        lead,
    )
    if rates.physics_hz < 240:
        raise _err("sim.physics_hz", f"must be >= 240, got {rates.physics_hz}")
    for k in ("control_hz", "odom_rate_hz"):
        if rates.physics_hz % getattr(rates, k):
            raise _err(
                f"sim.{k}", f"{getattr(rates, k)} must divide physics_hz {rates.physics_hz}"
            )
    if rates.odom_rate_hz < 10:
        raise _err("sim.odom_rate_hz", f"must be >= 10, got {rates.odom_rate_hz}")
    # The nodes' 10 Hz timers run on /clock: a slower clock would slow them down.
    if rates.clock_rate_hz < 10 or rates.odom_rate_hz % rates.clock_rate_hz:
        raise _err(
            "sim.clock_rate_hz",
            f"must be >= 10 and divide odom_rate_hz {rates.odom_rate_hz}, "
            f"got {rates.clock_rate_hz}",
        )

    sname = top.get("name", name)
    if not isinstance(sname, str) or not sname:
        raise _err("name", f"must be a non-empty string, got {sname!r}")
    desc = top.get("description", "")
    if not isinstance(desc, str):
        raise _err("description", f"must be a string, got {desc!r}")
    return Scenario(
        name=sname,
        description=desc.strip(),
        source=None,
        mission_path=mission_path,
        mission_document=document,
        plan_path=plan_path,
        delta=delta,
        vehicles=tuple(vehicles),
        deconfliction=deconfliction,
        timing=timing,
        rates=rates,
        parameters=params,
    )


def shipped_scenarios() -> dict[str, Path]:
    """Name -> file of every shipped scenario (source tree, else the installed share)."""
    dirs = [SCENARIO_DIR]
    try:
        from ament_index_python.packages import get_package_share_directory

        dirs.append(Path(get_package_share_directory("l2f_sim")) / "scenarios")
    except Exception:  # noqa: BLE001 -- no ament index: the source tree only
        pass
    found: dict[str, Path] = {}
    for d in dirs:
        for f in sorted(d.glob("*.yaml")):
            found.setdefault(f.stem, f)
    return found


def resolve_scenario(name_or_path: str) -> Path:
    """A shipped scenario's name (``headon_2uas``) or a path -> the file."""
    p = Path(name_or_path)
    if p.is_file():
        return p.resolve()
    shipped = shipped_scenarios()
    if name_or_path in shipped:
        return shipped[name_or_path]
    raise ValueError(
        f"scenario {name_or_path!r}: no such file and no shipped scenario of that name "
        f"(shipped: {', '.join(sorted(shipped))})"
    )


PLAN_FILE_SCENARIO = "plan_file"
"""The shipped scenario a plan file (``.npz``) given as the scenario is flown with."""

MISSION_FILE_SCENARIO = "mission_file"
"""The shipped scenario a mission file given as the scenario is planned and flown with."""

_MISSION_KEYS = frozenset({"dt", "duration", "regions", "uas"})
"""Keys every mission document has and no scenario file does."""


def load_scenario(name_or_path: str | Path, overrides: dict | None = None) -> Scenario:
    """Read and validate a scenario file (a path or a shipped name).

    A path ending in ``.npz`` is a plan file: the shipped :data:`PLAN_FILE_SCENARIO`
    flies it (its parameter ``plan``), named after the file. A YAML file holding a mission
    (the planner's format) is planned and flown by :data:`MISSION_FILE_SCENARIO` alike.
    """
    given = Path(str(name_or_path))
    if given.suffix == ".npz":
        if "plan" in (overrides or {}):
            raise ValueError(f"--set plan: the plan file is the scenario given, {str(given)!r}")
        if not given.is_file():
            raise ValueError(f"plan file {str(given)!r}: no such file")
        from l2f_planner.plan_file import plan_mission_document, read_plan

        try:
            plan_mission_document(read_plan(given))
        except (OSError, ValueError) as exc:
            raise ValueError(f"plan file {str(given)!r}: {exc}") from None
        sc = _load_as(PLAN_FILE_SCENARIO, "plan", given.resolve(), overrides, "plan file")
        return Scenario(**{**sc.__dict__, "name": given.stem})
    path = resolve_scenario(str(name_or_path))
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not valid YAML: {exc}") from None
    if isinstance(data, Mapping) and _MISSION_KEYS <= data.keys():
        return _mission_file_scenario(path, overrides)
    try:
        sc = parse_scenario(data, name=path.stem, base_dir=path.parent, overrides=overrides)
    except ValueError as exc:
        raise ValueError(f"{path.name}: {exc}") from None
    return Scenario(**{**sc.__dict__, "source": path})


def _mission_file_scenario(path: Path, overrides: dict | None) -> Scenario:
    from l2f_planner.mission import load_mission

    try:
        load_mission(path)
    except (OSError, ValueError) as exc:
        raise ValueError(f"mission file {str(path)!r}: {exc}") from None
    sc = _load_as(MISSION_FILE_SCENARIO, "mission", path, overrides, "mission file")
    return Scenario(**{**sc.__dict__, "name": path.stem})


def _load_as(scenario: str, key: str, path: Path, overrides, kind: str) -> Scenario:
    """The shipped ``scenario`` with its parameter ``key`` = ``path``; errors name the file.

    (The user gave the file, not the scenario: "plan file 'x.npz': vehicles[1]...", not
    "plan_file.yaml: vehicles[1]...".)
    """
    try:
        return load_scenario(scenario, {**(overrides or {}), key: str(path)})
    except ValueError as exc:
        why = str(exc).removeprefix(f"{scenario}.yaml: ")
        raise ValueError(f"{kind} {str(path)!r}: {why}") from None
