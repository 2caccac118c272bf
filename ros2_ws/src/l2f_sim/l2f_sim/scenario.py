"""Scenario files: which vehicles fly which missions, with or without deconfliction.

A scenario (YAML, documented in ``scenarios/README.md``) names the mission (the planner's
mission format, a plan file, or a mission generator), the vehicles' ids and initial states,
the separation ``delta``, the deconfliction settings and the simulator's rates and timing.
:func:`load_scenario` reads a shipped scenario or a file, a plan file or a mission file.
The parts live beside this module: the parsed types (:mod:`l2f_sim.scenario_model`), the
parser (:mod:`l2f_sim.scenario_parse`), the ``deconfliction`` settings taken from the
CA-MPC node's parameter table (:mod:`l2f_sim.scenario_deconfliction`) and the entry checks
(:mod:`l2f_sim.scenario_checks`); their public names are importable from here.

No rclpy here: ``./l2f sim`` and the tests use it before any node runs.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import yaml

from l2f_sim.scenario_deconfliction import OTHERS_RULES, POLICIES, SCORINGS, Deconfliction
from l2f_sim.scenario_model import Scenario, SimRates, Timing, VehicleSpec
from l2f_sim.scenario_parse import (
    GENERATORS,
    HOLDS,
    _mission_dirs,
    check_spawn,
    parse_override,
    parse_scenario,
)

__all__ = [
    "GENERATORS",
    "HOLDS",
    "MISSION_FILE_SCENARIO",
    "OTHERS_RULES",
    "PLAN_FILE_SCENARIO",
    "POLICIES",
    "SCENARIO_DIR",
    "SCORINGS",
    "Deconfliction",
    "Scenario",
    "SimRates",
    "Timing",
    "VehicleSpec",
    "_mission_dirs",
    "check_spawn",
    "load_scenario",
    "parse_override",
    "parse_scenario",
    "resolve_scenario",
    "shipped_scenarios",
]

SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"
"""Shipped scenarios in the source tree (the installed copy is under share/l2f_sim)."""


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
