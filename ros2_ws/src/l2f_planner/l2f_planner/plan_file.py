"""Plan files (``.npz``), as specified in ``docs/file-formats.md``.

Required keys: ``dt`` (float, ()), ``uas_ids`` (int64, (U,)), ``positions`` and
``velocities`` (float64, (U, N+1, 3)) [m, m/s, ENU], ``rho`` (float64, (U,)) exact
robustness = tube radius [m], ``plan_time_s`` (float64, (U,)) [s]. Extra keys written
here: ``accelerations`` (U, N+1, 3) [m/s^2], ``plan_cpu_s`` (U,) [s], ``status`` (U,)
str, ``mode`` () str, ``delta`` () [m], ``rho_mission`` () [m], ``mission_name`` () str,
``seed`` () int, ``build_time_s`` () [s], ``iterations`` (U,) int, and
``mission_yaml`` () str: the mission document the plan was made for (the planner's YAML
format), so that a flight of the plan file alone can be scored on the mission's formulas
(:func:`plan_mission`). Files are written atomically (temporary file in the same folder,
then ``os.replace``), so a reader never sees half a plan.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from l2f_core.files import atomic_savez
from l2f_planner.fleet import FleetPlan
from l2f_planner.mission import Mission, parse_mission

REQUIRED_KEYS = ("dt", "uas_ids", "positions", "velocities", "rho", "plan_time_s")

MISSION_KEY = "mission_yaml"
"""Optional key: the mission document (YAML text) the plan was made for."""


@dataclass(frozen=True, eq=False)
class PlanFile:
    """Contents of a plan file (required keys; ``extra`` holds every other key).

    Attributes
    ----------
    dt : float
        Sampling time [s].
    uas_ids : (U,) int64 array
    positions, velocities : (U, N+1, 3) float64 arrays [m, m/s, ENU]
    rho : (U,) float64 array
        Tube radii [m].
    plan_time_s : (U,) float64 array [s]
    extra : dict of str to array
    """

    dt: float
    uas_ids: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    rho: np.ndarray
    plan_time_s: np.ndarray
    extra: dict


def plan_arrays(
    plan: FleetPlan, mission_name: str = "", seed: int = 0, mission_document: dict | None = None
) -> dict[str, np.ndarray]:
    """The arrays a plan file holds for ``plan`` (``mission_document``: its mission, kept)."""
    kept = {}
    if mission_document is not None:
        doc = {"name": mission_name, **mission_document} if mission_name else mission_document
        kept[MISSION_KEY] = np.array(yaml.safe_dump(doc, sort_keys=False))
    return {
        "dt": np.float64(plan.dt),
        "uas_ids": np.asarray(plan.uas_ids, dtype=np.int64),
        "positions": np.asarray(plan.positions, dtype=np.float64),
        "velocities": np.asarray(plan.velocities, dtype=np.float64),
        "rho": np.asarray(plan.rho, dtype=np.float64),
        "plan_time_s": np.asarray(plan.plan_time_s, dtype=np.float64),
        "plan_cpu_s": np.asarray(plan.plan_cpu_s, dtype=np.float64),
        "accelerations": np.asarray(plan.accelerations, dtype=np.float64),
        "status": np.array([s.value for s in plan.statuses]),
        "mode": np.array(plan.mode.value),
        "delta": np.float64(plan.delta),
        "rho_mission": np.float64(plan.rho_mission),
        "mission_name": np.array(mission_name),
        "seed": np.int64(seed),
        "build_time_s": np.float64(plan.build_time_s),
        "iterations": np.asarray(plan.iterations, dtype=np.int64),
        **kept,
    }


def _validate(arrays: dict) -> None:
    for key in REQUIRED_KEYS:
        if key not in arrays:
            raise ValueError(f"plan file is missing key {key!r}")
    u = np.asarray(arrays["uas_ids"]).shape
    p = np.asarray(arrays["positions"]).shape
    if len(u) != 1 or len(p) != 3 or p[0] != u[0] or p[2] != 3:
        raise ValueError(f"positions must be (U, N+1, 3) with U = len(uas_ids), got {p}, {u}")
    for key in ("velocities",):
        if np.asarray(arrays[key]).shape != p:
            raise ValueError(
                f"{key} must have the shape of positions {p}, got {np.asarray(arrays[key]).shape}"
            )
    for key in ("rho", "plan_time_s"):
        if np.asarray(arrays[key]).shape != u:
            raise ValueError(f"{key} must be (U,) = {u}, got {np.asarray(arrays[key]).shape}")
    dt = np.asarray(arrays["dt"])
    if dt.shape != () or dt.dtype.kind not in "fiu" or not np.isfinite(dt) or dt <= 0:
        raise ValueError(f"dt must be a finite number > 0 [s], got {arrays['dt']!r}")
    ids = np.asarray(arrays["uas_ids"])
    if ids.dtype.kind not in "iu" or np.unique(ids).size != ids.size:
        raise ValueError(f"uas_ids must be distinct integers, got {ids.tolist()!r}")
    for key in ("positions", "velocities", "rho", "plan_time_s"):
        a = np.asarray(arrays[key])
        if a.dtype.kind not in "fiu":
            raise ValueError(f"{key} must be numbers, got dtype {a.dtype}")
        if not np.all(np.isfinite(a)):
            bad = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
            raise ValueError(f"{key} holds a non-finite value {a[bad]!r} at index {bad}")


def write_plan(path, arrays: dict) -> Path:
    """Write plan arrays (see :func:`plan_arrays`) to ``path`` atomically; returns the path."""
    _validate(arrays)
    return atomic_savez(path, arrays)


def read_plan(path) -> PlanFile:
    """Read and check a plan file (``ValueError`` naming the key and value at fault)."""
    with open(path, "rb") as fh:
        if fh.read(4) != b"PK\x03\x04":  # what np.savez writes: a zip archive
            raise ValueError("not a plan file: an .npz (zip archive of arrays) was expected")
    with np.load(Path(path), allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    _validate(arrays)
    extra = {k: v for k, v in arrays.items() if k not in REQUIRED_KEYS}
    return PlanFile(
        float(arrays["dt"]),
        arrays["uas_ids"].astype(np.int64),
        arrays["positions"].astype(np.float64),
        arrays["velocities"].astype(np.float64),
        arrays["rho"].astype(np.float64),
        arrays["plan_time_s"].astype(np.float64),
        extra,
    )


def plan_mission_document(plan: PlanFile) -> dict | None:
    """The mission document a plan file keeps (``mission_yaml``), checked; None without one.

    Raises ``ValueError`` (naming ``mission_yaml``) when it is not a valid mission of the
    plan's vehicles, sampling time and horizon: a flight scored on another mission's
    formulas would report a robustness that means nothing.
    """
    kept = _kept_mission(plan)
    return None if kept is None else kept[0]


def plan_mission(plan: PlanFile) -> Mission | None:
    """The :class:`~l2f_planner.mission.Mission` a plan file keeps, or None (see above)."""
    kept = _kept_mission(plan)
    return None if kept is None else kept[1]


def _kept_mission(plan: PlanFile) -> tuple[dict, Mission] | None:
    if MISSION_KEY not in plan.extra:
        return None
    text = plan.extra[MISSION_KEY]
    if text.shape != () or text.dtype.kind != "U":
        raise ValueError(
            f"{MISSION_KEY} must be a string (), got dtype {text.dtype}, shape {text.shape}"
        )
    try:
        doc = yaml.safe_load(str(text))
    except yaml.YAMLError as exc:
        raise ValueError(f"{MISSION_KEY}: not valid YAML: {exc}") from None
    try:
        mission = parse_mission(doc)
    except ValueError as exc:
        raise ValueError(f"{MISSION_KEY}: {exc}") from None
    _check_mission(mission, plan)
    return doc, mission


def _check_mission(mission: Mission, plan: PlanFile) -> None:
    ids, n = plan.uas_ids.tolist(), plan.positions.shape[1] - 1
    if mission.uas_ids.tolist() != ids:
        raise ValueError(
            f"{MISSION_KEY}: the mission's vehicles {mission.uas_ids.tolist()} are not the "
            f"plan's uas_ids {ids}"
        )
    if abs(mission.dt - plan.dt) > 1e-9 or mission.n_steps != n:
        raise ValueError(
            f"{MISSION_KEY}: the mission's dt {mission.dt:g} s and N {mission.n_steps} are not "
            f"the plan's {plan.dt:g} s and {n}"
        )
