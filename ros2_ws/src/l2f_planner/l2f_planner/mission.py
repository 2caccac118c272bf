"""Mission files: named boxes, per-UAS STL missions, shared obstacles and separation.

A mission file is YAML (units SI, frame ENU, times in seconds)::

    name: reach_avoid_2uas          # optional, default: the file's stem
    dt: 0.1                         # sampling time [s], > 0
    duration: 4.0                   # plan length T [s], a multiple of dt; N = T / dt
    delta: 0.1                      # pairwise separation [m], inf-norm, > 0
    limits: {v_max: 2.0, a_max: 5.9}  # optional per-axis bounds [m/s, m/s^2]
    regions:                        # named boxes, lo < hi on every axis [m]
      arena: {lo: [-2, -2, 0], hi: [2, 2, 2.5], kind: workspace}
      wall:  {lo: [-0.1, -2, 0], hi: [0.1, 2, 1.5], kind: unsafe}
      goal_1: {lo: [1.3, -0.2, 0.8], hi: [1.7, 0.2, 1.2], kind: goal}
    obstacles: [wall]               # optional: every UAS adds G_[0,T] not (p in wall)
    workspace: arena                # optional: every UAS adds G_[0,T] (p in arena)
    uas:
      - id: 1                       # optional int, default index + 1; unique
        initial: {position: [-1.5, 0, 1], velocity: [0, 0, 0]}   # velocity optional
        duration: 4.0               # optional, must equal the mission's (one plan file)
        dt: 0.1                     # optional, likewise
        mission:                    # an STL formula, see below
          eventually: {interval: [0, 4], formula: {in: goal_1}}

``kind`` (``goal``, ``unsafe``, ``workspace`` or ``region``, the default) only colours plots.

A formula is a mapping with exactly one operator key:

=====================================================  =========================================
``{in: NAME}``                                          the UAS is in region NAME
``{not: F}``                                            negation
``{and: [F, ...]}`` / ``{or: [F, ...]}``                conjunction / disjunction (>= 1 argument)
``{eventually: {interval: [a, b], formula: F}}``        F holds at some time in [t+a, t+b] [s]
``{always: {interval: [a, b], formula: F}}``            F holds at every time in [t+a, t+b] [s]
=====================================================  =========================================

Operators nest, e.g. "visit A, then B" is
``{eventually: {interval: [0, 2], formula: {and: [{in: A}, {eventually: {interval: [0, 2],
formula: {in: B}}}]}}}``. Interval ends must be multiples of ``dt``, ``0 <= a <= b``, and the
formula's horizon must not exceed ``duration``. The centralised (Fly-by-logic) mission is
the conjunction of every UAS's formula and ``G_[0,T] |p_j - p_j'|_inf >= delta`` for each
pair. Any invalid entry raises ``ValueError`` naming its path, e.g.
``uas[2].mission.and[1].eventually.interval``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import Enum
from itertools import combinations
from pathlib import Path

import numpy as np
import yaml

from l2f_planner.fly_by_logic import KinematicLimits
from l2f_planner.stl import (
    Always,
    And,
    Box,
    Eventually,
    Formula,
    InBox,
    Not,
    Or,
    Separated,
    relabel,
)


class RegionKind(Enum):
    """What a region is for (plotting and documentation only)."""

    GOAL = "goal"
    UNSAFE = "unsafe"
    WORKSPACE = "workspace"
    REGION = "region"


@dataclass(frozen=True)
class Region:
    """A named box of the mission file."""

    name: str
    box: Box
    kind: RegionKind = RegionKind.REGION


@dataclass(frozen=True)
class UasMission:
    """One UAS: id, initial state and its full STL formula (agent 0).

    Attributes
    ----------
    uas_id : int
    position0 : tuple of 3 floats
        Initial position [m, ENU].
    velocity0 : tuple of 3 floats
        Initial velocity [m/s].
    formula : Formula
        The UAS's mission conjoined with the shared obstacles / workspace; reads agent 0.
    """

    uas_id: int
    position0: tuple[float, float, float]
    velocity0: tuple[float, float, float]
    formula: Formula


@dataclass(frozen=True)
class Mission:
    """A parsed, validated mission file.

    Attributes
    ----------
    name : str
    dt : float
        Sampling time [s].
    duration_s : float
        Plan length ``T = N dt`` [s].
    delta : float
        Pairwise separation [m] (inf-norm).
    limits : KinematicLimits
    regions : tuple of Region
    uas : tuple of UasMission
    """

    name: str
    dt: float
    duration_s: float
    delta: float
    limits: KinematicLimits
    regions: tuple[Region, ...]
    uas: tuple[UasMission, ...]

    @property
    def n_steps(self) -> int:
        """Horizon ``N`` [steps]."""
        return int(round(self.duration_s / self.dt))

    @property
    def uas_ids(self) -> np.ndarray:
        """(U,) int64 vehicle ids in file order."""
        return np.array([u.uas_id for u in self.uas], dtype=np.int64)

    def initial_states(self) -> np.ndarray:
        """(U, 2, 3) rows ``p0`` [m] and ``v0`` [m/s] of every UAS."""
        return np.array([[u.position0, u.velocity0] for u in self.uas], dtype=float)

    def separation_formula(self) -> Formula | None:
        """``AND_{j < j'} G_[0,N] |p_j - p_j'|_inf >= delta`` over agents ``0..U-1``."""
        pairs = [
            Always(Separated(a, b, self.delta), 0, self.n_steps)
            for a, b in combinations(range(len(self.uas)), 2)
        ]
        return And(tuple(pairs)) if pairs else None

    def joint_formula(self, separation: bool = True) -> Formula:
        """Fly-by-logic's centralised mission: every UAS's formula (agent j) and separation."""
        parts = [relabel(u.formula, {0: j}) for j, u in enumerate(self.uas)]
        sep = self.separation_formula() if separation else None
        if sep is not None:
            parts.extend(sep.args)
        return And(tuple(parts))

    def with_initial_positions(self, positions) -> Mission:
        """Copy with new initial positions, (U, 3) [m] (benchmarks vary them)."""
        p = np.asarray(positions, dtype=float)
        if p.shape != (len(self.uas), 3) or not np.all(np.isfinite(p)):
            raise ValueError(f"positions must be finite ({len(self.uas)}, 3), got {p.shape}")
        uas = tuple(replace(u, position0=tuple(map(float, q))) for u, q in zip(self.uas, p))
        return replace(self, uas=uas)


def _err(path: str, msg: str) -> ValueError:
    return ValueError(f"{path}: {msg}")


def _mapping(value, path: str, allowed: set[str], required: set[str] = frozenset()) -> dict:
    if not isinstance(value, dict):
        raise _err(path, f"must be a mapping, got {value!r}")
    for key in value:
        if key not in allowed:
            raise _err(f"{path}.{key}", f"unknown key (allowed: {', '.join(sorted(allowed))})")
    for key in required:
        if key not in value:
            raise _err(f"{path}.{key}", "is required")
    return value


def _number(value, path: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _err(path, f"must be a finite number, got {value!r}")
    if positive and value <= 0:
        raise _err(path, f"must be > 0, got {value!r}")
    return float(value)


def _triple(value, path: str) -> tuple[float, float, float]:
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise _err(path, f"must be a list of 3 numbers, got {value!r}")
    return tuple(_number(v, f"{path}[{i}]") for i, v in enumerate(value))


def _steps(seconds: float, dt: float, path: str) -> int:
    q = seconds / dt
    k = int(round(q))
    if abs(k - q) > 1e-6 * max(1.0, abs(q)):
        raise _err(path, f"{seconds!r} s is not a multiple of dt={dt!r} s")
    return k


_OPERATORS = ("in", "not", "and", "or", "eventually", "always")


class _FormulaParser:
    def __init__(self, regions: dict[str, Region], dt: float, n_steps: int):
        self.regions = regions
        self.dt = dt
        self.n_steps = n_steps

    def parse(self, node, path: str, offset: int = 0) -> Formula:
        """Formula of ``node``; ``offset``: steps the enclosing operators already reach."""
        if not isinstance(node, dict) or len(node) != 1:
            raise _err(
                path,
                f"a formula is a mapping with one operator key "
                f"({', '.join(_OPERATORS)}), got {node!r}",
            )
        ((op, arg),) = node.items()
        sub = f"{path}.{op}"
        if op == "in":
            if not isinstance(arg, str) or arg not in self.regions:
                raise _err(sub, f"unknown region {arg!r} (known: {', '.join(self.regions)})")
            return InBox(self.regions[arg].box)
        if op == "not":
            return Not(self.parse(arg, sub, offset))
        if op in ("and", "or"):
            if not isinstance(arg, list) or not arg:
                raise _err(sub, f"needs a non-empty list of formulas, got {arg!r}")
            args = tuple(self.parse(a, f"{sub}[{i}]", offset) for i, a in enumerate(arg))
            return (And if op == "and" else Or)(args)
        if op in ("eventually", "always"):
            body = _mapping(arg, sub, {"interval", "formula"}, {"interval", "formula"})
            ipath = f"{sub}.interval"
            iv = body["interval"]
            if not isinstance(iv, list | tuple) or len(iv) != 2:
                raise _err(ipath, f"must be [a, b] in seconds, got {iv!r}")
            a, b = (_number(v, f"{ipath}[{i}]") for i, v in enumerate(iv))
            if a < 0 or b < 0:
                raise _err(ipath, f"must not be negative, got [{a}, {b}]")
            if b < a:
                raise _err(ipath, f"is reversed (b < a), got [{a}, {b}]")
            ka, kb = _steps(a, self.dt, ipath), _steps(b, self.dt, ipath)
            if offset + kb > self.n_steps:
                raise _err(
                    ipath,
                    f"reaches {(offset + kb) * self.dt:g} s (with the enclosing operators), "
                    f"beyond the duration {self.n_steps * self.dt:g} s",
                )
            inner = self.parse(body["formula"], f"{sub}.formula", offset + kb)
            return (Eventually if op == "eventually" else Always)(inner, ka, kb)
        raise _err(path, f"unknown operator {op!r} (known: {', '.join(_OPERATORS)})")


_TOP_KEYS = {
    "name",
    "dt",
    "duration",
    "delta",
    "limits",
    "regions",
    "obstacles",
    "workspace",
    "uas",
}


def parse_mission(data, name: str = "mission") -> Mission:
    """Validate a mission mapping (the YAML document) and build its formulas.

    Parameters
    ----------
    data : dict
        The document, see the module docstring.
    name : str
        Default name when the document has none.

    Raises
    ------
    ValueError
        Naming the offending entry's path.
    """
    top = _mapping(data, "mission", _TOP_KEYS, {"dt", "duration", "regions", "uas"})
    dt = _number(top["dt"], "dt", positive=True)
    duration = _number(top["duration"], "duration", positive=True)
    n_steps = _steps(duration, dt, "duration")
    delta = _number(top.get("delta", 0.1), "delta", positive=True)
    lim = _mapping(top.get("limits", {}), "limits", {"v_max", "a_max"})
    default = KinematicLimits()
    limits = KinematicLimits(
        _number(lim.get("v_max", default.v_max), "limits.v_max", positive=True),
        _number(lim.get("a_max", default.a_max), "limits.a_max", positive=True),
    )

    regions_raw = top["regions"]
    if not isinstance(regions_raw, dict) or not regions_raw:
        raise _err("regions", f"must be a non-empty mapping of name: box, got {regions_raw!r}")
    regions: dict[str, Region] = {}
    for rname, spec in regions_raw.items():
        rpath = f"regions.{rname}"
        spec = _mapping(spec, rpath, {"lo", "hi", "kind"}, {"lo", "hi"})
        lo, hi = _triple(spec["lo"], f"{rpath}.lo"), _triple(spec["hi"], f"{rpath}.hi")
        try:
            box = Box(lo, hi)
        except ValueError as exc:
            raise _err(f"{rpath}.hi", str(exc)) from None
        kind_raw = spec.get("kind", "region")
        try:
            kind = RegionKind(kind_raw)
        except ValueError:
            raise _err(
                f"{rpath}.kind",
                f"unknown kind {kind_raw!r} (known: {', '.join(k.value for k in RegionKind)})",
            ) from None
        regions[str(rname)] = Region(str(rname), box, kind)

    shared: list[Formula] = []
    obstacles = top.get("obstacles", [])
    if not isinstance(obstacles, list):
        raise _err("obstacles", f"must be a list of region names, got {obstacles!r}")
    for i, ob in enumerate(obstacles):
        if ob not in regions:
            raise _err(f"obstacles[{i}]", f"unknown region {ob!r}")
        shared.append(Always(Not(InBox(regions[ob].box)), 0, n_steps))
    if "workspace" in top:
        ws = top["workspace"]
        if ws not in regions:
            raise _err("workspace", f"unknown region {ws!r}")
        shared.append(Always(InBox(regions[ws].box), 0, n_steps))

    uas_raw = top["uas"]
    if not isinstance(uas_raw, list) or not uas_raw:
        raise _err("uas", f"must be a non-empty list, got {uas_raw!r}")
    parser = _FormulaParser(regions, dt, n_steps)
    uas: list[UasMission] = []
    seen: dict[int, int] = {}
    for j, spec in enumerate(uas_raw):
        upath = f"uas[{j}]"
        spec = _mapping(
            spec, upath, {"id", "initial", "mission", "duration", "dt"}, {"initial", "mission"}
        )
        uid = spec.get("id", j + 1)
        if isinstance(uid, bool) or not isinstance(uid, int):
            raise _err(f"{upath}.id", f"must be an int, got {uid!r}")
        if uid in seen:
            raise _err(f"{upath}.id", f"duplicate id {uid} (also uas[{seen[uid]}])")
        seen[uid] = j
        for key, ref in (("dt", dt), ("duration", duration)):
            if key in spec:
                v = _number(spec[key], f"{upath}.{key}", positive=True)
                if abs(v - ref) > 1e-9 * max(1.0, ref):
                    raise _err(
                        f"{upath}.{key}",
                        f"{v!r} differs from the mission's {ref!r}: "
                        "a plan file holds one dt and one horizon",
                    )
        init = _mapping(
            spec["initial"], f"{upath}.initial", {"position", "velocity"}, {"position"}
        )
        p0 = _triple(init["position"], f"{upath}.initial.position")
        v0 = _triple(init.get("velocity", [0.0, 0.0, 0.0]), f"{upath}.initial.velocity")
        if max(abs(v) for v in v0) > limits.v_max:
            raise _err(f"{upath}.initial.velocity", f"{list(v0)} exceeds v_max={limits.v_max}")
        own = parser.parse(spec["mission"], f"{upath}.mission")
        if own.horizon > n_steps:
            raise _err(
                f"{upath}.mission",
                f"horizon {own.horizon * dt:g} s exceeds the duration {duration:g} s",
            )
        formula = own
        for extra in shared:
            formula = formula & extra
        uas.append(UasMission(int(uid), p0, v0, formula))

    mname = top.get("name", name)
    if not isinstance(mname, str):
        raise _err("name", f"must be a string, got {mname!r}")
    return Mission(mname, dt, duration, delta, limits, tuple(regions.values()), tuple(uas))


def shipped_mission_dirs() -> list[Path]:
    """Where the shipped missions live: the source tree, then the install (ament index)."""
    dirs = [Path(__file__).resolve().parents[1] / "missions"]
    try:
        from ament_index_python.packages import get_package_share_directory

        dirs.append(Path(get_package_share_directory("l2f_planner")) / "missions")
    except Exception:  # noqa: BLE001 -- no ament index (plain PYTHONPATH): source tree only
        pass
    return dirs


def resolve_mission_file(name_or_path) -> Path:
    """A mission file's path, or a shipped mission's name (``case_study_4uas``) -> its file."""
    given = Path(str(name_or_path))
    if given.is_file():
        return given
    if given.parent == Path(".") and not given.suffix:
        for d in shipped_mission_dirs():
            if (d / f"{given}.yaml").is_file():
                return d / f"{given}.yaml"
    names = sorted({f.stem for d in shipped_mission_dirs() for f in d.glob("*.yaml")})
    raise ValueError(
        f"mission {str(name_or_path)!r}: no such file and no shipped mission of that name "
        f"(shipped: {', '.join(names)})"
    )


def load_mission(path) -> Mission:
    """Read and validate a mission YAML file (see the module docstring)."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not valid YAML: {exc}") from None
    return parse_mission(data, name=path.stem)
