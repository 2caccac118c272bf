"""The lockstep fleet from Python: one call with keyword arguments, results as objects.

::

    from l2f_sim.lockstep.api import fly_fleet

    results = fly_fleet("circle_swap:n=16", methods=("pairwise", "orca"), seeds=4)
    for r in results.values():
        print(r)                      # FleetResult(pairwise, circle_swap:n=16: 4/4 keep ...)
        r.runs[0].min_separation_m    # one run's figures
        r.to_dict()                   # = its fleet.json

``./l2f fleet`` is a thin layer over :func:`fly_fleet`; both write the same files
(``shared/spec/fleet-runs.md``) and resume the same way.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from l2f_sim.lockstep.campaign import fleet_campaign, is_plan_file, scenario_plans
from l2f_sim.lockstep.registry import DEFAULT_METHOD, method_names


@dataclass(frozen=True)
class CpuPerCycle:
    """Process time of one UAS' method per 10 Hz cycle over every UAS and cycle [ms]."""

    p50: float
    p99: float
    max: float


@dataclass(frozen=True)
class FleetRun:
    """One flown run of a fleet (the fleet.json entry of ``shared/spec/fleet-runs.md``)."""

    seed: int
    uas: int
    flown: Path
    """The flown positions (``flown_seed<k>.npz``)."""
    min_separation_m: float | None
    time_below_delta_s: float
    collisions: int
    reached: int
    missions_kept: int
    completion_s: float | None
    plan_duration_s: float
    deadlock: bool
    cpu_ms_per_uas_cycle: CpuPerCycle
    messages_per_uas_s: float
    bytes_per_uas_s: float
    flight_s: float
    lost_deliveries: int

    @classmethod
    def from_entry(cls, entry: dict, out: Path) -> FleetRun:
        """The run of a fleet.json entry written into ``out``."""
        values = dict(entry)
        values["flown"] = Path(out) / values["flown"]
        values["cpu_ms_per_uas_cycle"] = CpuPerCycle(**values["cpu_ms_per_uas_cycle"])
        return cls(**values)

    def keeps(self, delta: float) -> bool:
        """Whether every pair stayed at least ``delta`` apart [m]."""
        return self.min_separation_m is None or self.min_separation_m >= delta


@dataclass(frozen=True)
class FleetResult:
    """One method's runs of one scenario, and where they were written."""

    scenario: str
    method: str
    delta: float
    """Minimum separation [m]."""
    delay_ms: float
    loss: float
    vehicles: str
    """``"model"`` (the double integrator) or ``"physics"`` (PyBullet Crazyflies)."""
    runs: tuple[FleetRun, ...]
    out: Path
    """The directory holding this method's fleet.json."""

    @property
    def separated(self) -> int:
        """Runs that kept ``delta`` everywhere."""
        return sum(r.keeps(self.delta) for r in self.runs)

    @property
    def all_reached(self) -> int:
        """Runs in which every UAS reached its goal."""
        return sum(r.reached == r.uas for r in self.runs)

    @property
    def deadlocks(self) -> int:
        """Runs with a deadlocked UAS."""
        return sum(r.deadlock for r in self.runs)

    @property
    def min_separation_m(self) -> float | None:
        """The smallest separation of any run [m] (None: no pair)."""
        values = [r.min_separation_m for r in self.runs if r.min_separation_m is not None]
        return min(values) if values else None

    def to_dict(self) -> dict:
        """The fleet.json document of this result (paths relative to :attr:`out`)."""
        runs = []
        for r in self.runs:
            entry = asdict(r)
            entry["flown"] = r.flown.name
            runs.append(entry)
        return {
            "scenario": self.scenario,
            "method": self.method,
            "delta": self.delta,
            "delay_ms": self.delay_ms,
            "loss": self.loss,
            "vehicles": self.vehicles,
            "runs": runs,
            "summary": {
                "runs": len(self.runs),
                "separated": self.separated,
                "all_reached": self.all_reached,
                "deadlocks": self.deadlocks,
            },
        }

    def __repr__(self) -> str:
        n = len(self.runs)
        sep = "-" if self.min_separation_m is None else f"{self.min_separation_m:.3f} m"
        name = Path(self.scenario).name if is_plan_file(self.scenario) else self.scenario
        return (
            f"FleetResult({self.method}, {name.split(',')[0]}: {self.separated}/{n} "
            f"keep {self.delta:g} m, {self.all_reached}/{n} reach every goal, "
            f"{self.deadlocks} deadlocked, closest {sep}, {self.vehicles})"
        )

    @classmethod
    def from_document(cls, doc: dict, out: Path) -> FleetResult:
        """The result of a fleet.json document written into ``out``."""
        return cls(
            scenario=doc["scenario"],
            method=doc["method"],
            delta=float(doc["delta"]),
            delay_ms=float(doc["delay_ms"]),
            loss=float(doc["loss"]),
            vehicles=doc["vehicles"],
            runs=tuple(FleetRun.from_entry(e, out) for e in doc["runs"]),
            out=Path(out),
        )


def default_out() -> Path:
    """``runs/fleet-<UTC time>`` under ``$L2F_ROOT`` (else the working directory)."""
    root = Path(os.environ.get("L2F_ROOT", Path.cwd()))
    return root / "runs" / time.strftime("fleet-%Y%m%d-%H%M%S", time.gmtime())


def check_fleet_arguments(
    scenario: str,
    methods: Sequence[str],
    seeds: int,
    delay_ms: float,
    loss: float,
    workers: int,
    out: Path | None,
) -> list[str]:
    """The methods, once every argument is checked (``ValueError`` naming the field)."""
    methods = [str(m).strip() for m in methods if str(m).strip()]
    if not methods:
        raise ValueError("--method: name at least one method")
    known = method_names()
    for m in methods:
        if m not in known:
            raise ValueError(f"--method: unknown method {m!r} (known: {', '.join(known)})")
    if len(set(methods)) != len(methods):
        raise ValueError(f"--method: a method is named twice in {','.join(methods)!r}")
    if isinstance(seeds, bool) or not isinstance(seeds, int | np.integer) or seeds < 1:
        raise ValueError(f"--seeds: must be an integer >= 1, got {seeds!r}")
    if not (np.isfinite(delay_ms) and delay_ms >= 0):
        raise ValueError(f"--delay-ms: must be finite and >= 0, got {delay_ms}")
    if not (np.isfinite(loss) and 0.0 <= loss < 1.0):
        raise ValueError(f"--loss: must be in [0, 1), got {loss}")
    if isinstance(workers, bool) or not isinstance(workers, int | np.integer) or workers < 1:
        raise ValueError(f"--workers: must be an integer >= 1, got {workers!r}")
    if out is not None and Path(out).exists() and not Path(out).is_dir():
        raise ValueError(f"--out: {str(out)!r} exists and is not a directory")
    scenario_plans(scenario, 0)  # the plan file or the generator, checked
    return methods


def fly_fleet(
    scenario: str,
    *,
    methods: Sequence[str] | str = (DEFAULT_METHOD,),
    seeds: int = 1,
    delay_ms: float = 0.0,
    loss: float = 0.0,
    physics: bool = False,
    out: str | Path | None = None,
    workers: int = 2,
) -> dict[str, FleetResult]:
    """Fly ``seeds`` runs of ``scenario`` with every method; method -> its result.

    ``scenario``: a plan file (``.npz``) or a generator spec (``circle_swap:n=16``);
    ``methods``: names of :func:`~l2f_sim.lockstep.registry.method_names` (a string may
    list several, comma-separated); ``delay_ms``, ``loss``: the link; ``physics``: the
    PyBullet Crazyflies fly instead of the double integrator; ``out``: the directory
    (default ``runs/fleet-<UTC time>``; one sub-directory per method when there are
    several). Bad arguments raise ``ValueError`` naming the field before anything is
    written. Runs already stored in ``out`` for the same job are read back.
    """
    if isinstance(methods, str):
        methods = methods.split(",")
    out = None if out is None else Path(out)
    names = check_fleet_arguments(scenario, methods, seeds, delay_ms, loss, workers, out)
    out = out or default_out()
    docs = fleet_campaign(
        scenario, names, int(seeds), float(delay_ms), float(loss), out, int(workers), physics
    )
    return {
        m: FleetResult.from_document(doc, out if len(names) == 1 else out / m)
        for m, doc in docs.items()
    }
