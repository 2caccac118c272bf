"""Parsing a scenario document: parameters, mission source, vehicles, timing, rates.

:func:`parse_scenario` validates the YAML mapping of a scenario (``scenarios/README.md``);
every invalid entry raises ``ValueError`` naming its path (``vehicles[1].initial.position``,
``deconfliction.policy``, ...). Parameters (``parameters: {n: 4}``) are substituted
wherever a value is the string ``${name}`` and can be overridden (``--set n=8``). No rclpy
here.
"""

from __future__ import annotations

import copy
import math
import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import yaml

from l2f_sim.params import CrazyflieParams
from l2f_sim.scenario_checks import (
    check_integer,
    check_mapping,
    check_number,
    check_triple,
    entry_error,
)
from l2f_sim.scenario_deconfliction import (
    DECONFLICTION_KEYS,
    parse_deconfliction,
    vehicle_parameters,
)
from l2f_sim.scenario_model import Scenario, SimRates, Timing, VehicleSpec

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
_PARAM_RE = re.compile(r"^\$\{([A-Za-z_][A-Za-z0-9_]*)\}$")


def _substitute(node, values: dict, path: str):
    """Replace every ``${name}`` string by ``values[name]`` (recursively)."""
    if isinstance(node, str):
        m = _PARAM_RE.match(node)
        if m is None:
            return node
        if m.group(1) not in values:
            raise entry_error(path, f"unknown parameter {m.group(1)!r} (known: {sorted(values)})")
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
        raise entry_error(path, f"must be {what}, got {value!r}{hint if not value else ''}")
    candidates = [base / value, Path(value)]
    if kind == "mission" and "/" not in value:
        candidates += [d / f"{value}.yaml" for d in _mission_dirs()]
    for c in candidates:
        if c.is_file():
            return c.resolve()
    raise entry_error(
        path, f"{kind} file {value!r} not found (looked in {base} and the shipped ones)"
    )


def _mission_dirs() -> list[Path]:
    """Where the planner's shipped missions live (source tree, then the install)."""
    from l2f_planner.mission import shipped_mission_dirs

    return shipped_mission_dirs()


def _generated_document(spec, path: str) -> dict:
    from l2f_planner.generators import circle_swap_document

    spec = check_mapping(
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
        raise entry_error(
            f"{path}.name", f"unknown generator {name!r} (known: {', '.join(GENERATORS)})"
        )
    n = check_integer(spec.pop("n", 4), f"{path}.n", minimum=1)
    kwargs = {k: check_number(v, f"{path}.{k}", positive=True) for k, v in spec.items()}
    try:
        return circle_swap_document(n, **kwargs)
    except ValueError as exc:
        raise entry_error(path, str(exc)) from None


def _vehicles(raw, path: str, defaults: list[VehicleSpec]) -> list[VehicleSpec]:
    """Vehicles of the file, completed from the mission's (or plan's) ``defaults``."""
    if raw is None:
        return defaults
    if not isinstance(raw, list) or not raw:
        raise entry_error(path, f"must be a non-empty list, got {raw!r}")
    known = {v.uas_id: v for v in defaults}
    out: list[VehicleSpec] = []
    seen: dict[int, int] = {}
    for j, spec in enumerate(raw):
        vpath = f"{path}[{j}]"
        spec = check_mapping(spec, vpath, {"id", "initial", "deconfliction"})
        if "id" not in spec:
            raise entry_error(vpath, "missing key 'id'")
        uid = check_integer(spec["id"], f"{vpath}.id")
        if uid in seen:
            raise entry_error(f"{vpath}.id", f"duplicate id {uid} (also {path}[{seen[uid]}])")
        seen[uid] = j
        if known and uid not in known:
            raise entry_error(
                f"{vpath}.id", f"id {uid} is not in the mission (has {sorted(known)})"
            )
        base = known.get(uid, VehicleSpec(uid, (0.0, 0.0, 0.0)))
        init = check_mapping(
            spec.get("initial"), f"{vpath}.initial", {"position", "velocity", "yaw"}
        )
        pos = (
            check_triple(init["position"], f"{vpath}.initial.position")
            if "position" in init
            else base.position
        )
        vel = (
            check_triple(init["velocity"], f"{vpath}.initial.velocity")
            if "velocity" in init
            else base.velocity
        )
        yaw = check_number(init.get("yaw", base.yaw), f"{vpath}.initial.yaw")
        out.append(VehicleSpec(uid, pos, vel, yaw))
    if known and sorted(seen) != sorted(known):
        missing = sorted(set(known) - set(seen))
        raise entry_error(path, f"the mission's vehicle(s) {missing} are missing")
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
            raise entry_error(
                f"{path}[{j}].initial.position",
                f"uas {vehicles[j].uas_id} at {pos[j].tolist()} is below the ground "
                f"(z >= {0.5 * prm.collision_height} m)",
            )
        for i in range(j):
            dxy = math.hypot(*(pos[j, :2] - pos[i, :2]))
            dz = abs(pos[j, 2] - pos[i, 2])
            if dxy < 2.0 * prm.collision_radius and dz < prm.collision_height:
                raise entry_error(
                    f"{path}[{j}].initial.position",
                    f"uas {vehicles[j].uas_id} at {pos[j].tolist()} spawns inside "
                    f"{path}[{i}] (uas {vehicles[i].uas_id} at {pos[i].tolist()})",
                )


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
    top = check_mapping(data, "scenario", _TOP_KEYS)
    raw_params = top.pop("parameters", None) or {}
    if not isinstance(raw_params, Mapping):
        raise entry_error("parameters", f"must be a mapping of name: value, got {raw_params!r}")
    params = {}
    for key, value in raw_params.items():
        if not isinstance(value, bool | int | float | str):
            raise entry_error(f"parameters.{key}", f"must be a scalar, got {value!r}")
        params[str(key)] = value
    for key, value in (overrides or {}).items():
        if key not in params:
            raise entry_error(
                f"--set {key}", f"unknown parameter (scenario has: {sorted(params)})"
            )
        params[key] = value
    top = _substitute(top, params, "")

    sources = [k for k in ("mission", "plan", "generator") if k in top]
    if len(sources) != 1:
        raise entry_error(
            "scenario", f"needs exactly one of mission, plan, generator; got {sources}"
        )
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
            raise entry_error("plan", f"{plan_path}: {exc}") from None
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
                raise entry_error("mission", f"{mission_path}: {exc}") from None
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
                raise entry_error(
                    f"vehicles[{j}].initial.position",
                    f"{list(v.position)} is {gap:.3f} m from the plan's first position "
                    f"{list(d.position)} (> 0.05 m)",
                )
    check_spawn(vehicles)

    delta = check_number(
        top.get("delta", mission_delta if mission_delta else 0.1), "delta", positive=True
    )
    fleet = check_mapping(top.get("deconfliction"), "deconfliction", DECONFLICTION_KEYS)
    deconfliction = parse_deconfliction(fleet, "deconfliction")
    vehicles = vehicle_parameters(vehicles, top.get("vehicles"), fleet, deconfliction)
    timing = _timing(top.get("timing"))
    rates = _sim_rates(top.get("sim"))

    sname = top.get("name", name)
    if not isinstance(sname, str) or not sname:
        raise entry_error("name", f"must be a non-empty string, got {sname!r}")
    desc = top.get("description", "")
    if not isinstance(desc, str):
        raise entry_error("description", f"must be a string, got {desc!r}")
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


def _timing(raw) -> Timing:
    """The ``timing`` mapping (None: the defaults)."""
    tim = check_mapping(raw, "timing", {"start_delay_s", "settle_s", "real_time_factor"})
    d = Timing()
    timing = Timing(
        check_number(
            tim.get("start_delay_s", d.start_delay_s), "timing.start_delay_s", nonneg=True
        ),
        check_number(tim.get("settle_s", d.settle_s), "timing.settle_s", nonneg=True),
        check_number(
            tim.get("real_time_factor", d.real_time_factor), "timing.real_time_factor", nonneg=True
        ),
    )
    return timing


def _sim_rates(raw) -> SimRates:
    """The ``sim`` mapping (None: the defaults), checked against each other."""
    sim = check_mapping(
        raw,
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
        raise entry_error(
            "sim.setpoint_hold", f"unknown hold {hold!r} (known: {', '.join(HOLDS)})"
        )
    jerk = sim.get("estimate_jerk", r.estimate_jerk)
    if not isinstance(jerk, bool):
        raise entry_error("sim.estimate_jerk", f"must be true or false, got {jerk!r}")
    follow = sim.get("follow_intended", r.follow_intended)
    if not isinstance(follow, bool):
        raise entry_error("sim.follow_intended", f"must be true or false, got {follow!r}")
    track = sim.get("track_intended", r.track_intended)
    if not isinstance(track, bool):
        raise entry_error("sim.track_intended", f"must be true or false, got {track!r}")
    lead = sim.get("lateral_lead_s", r.lateral_lead_s)
    if lead is not None:
        lead = check_number(lead, "sim.lateral_lead_s", nonneg=True)
        if lead > 1.0:
            raise entry_error("sim.lateral_lead_s", f"must be <= 1 s, got {lead}")
    rates = SimRates(
        *(
            check_integer(sim.get(k, getattr(r, k)), f"sim.{k}")
            for k in ("physics_hz", "control_hz", "odom_rate_hz")
        ),
        hold,
        jerk,
        check_integer(sim.get("clock_rate_hz", r.clock_rate_hz), "sim.clock_rate_hz"),
        follow,
        track,
        lead,
    )
    if rates.physics_hz < 240:
        raise entry_error("sim.physics_hz", f"must be >= 240, got {rates.physics_hz}")
    for k in ("control_hz", "odom_rate_hz"):
        if rates.physics_hz % getattr(rates, k):
            raise entry_error(
                f"sim.{k}", f"{getattr(rates, k)} must divide physics_hz {rates.physics_hz}"
            )
    if rates.odom_rate_hz < 10:
        raise entry_error("sim.odom_rate_hz", f"must be >= 10, got {rates.odom_rate_hz}")
    # The nodes' 10 Hz timers run on /clock: a slower clock would slow them down.
    if rates.clock_rate_hz < 10 or rates.odom_rate_hz % rates.clock_rate_hz:
        raise entry_error(
            "sim.clock_rate_hz",
            f"must be >= 10 and divide odom_rate_hz {rates.odom_rate_hz}, "
            f"got {rates.clock_rate_hz}",
        )
    return rates
