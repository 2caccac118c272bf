"""Campaigns of fleet runs: independent jobs on a local process pool, resumable, merged.

A job is one (scenario, method, seed, link) run. It writes ``flown_seed<k>.npz`` (the
keys of ``shared/spec/fleet-runs.md``) and ``run_seed<k>.json`` (its fleet.json entry
and the job that made it) into its method's directory, each atomically; a job whose two
files exist for the same job is not flown again. :func:`fleet_campaign` merges a
method's runs into ``fleet.json``. ``./l2f fleet`` and ``benchmarks/bench_fleet.py``
both go through here.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from l2f_core.files import atomic_savez, atomic_write_text
from l2f_sim.lockstep.generators import parse_generator
from l2f_sim.lockstep.harness import HarnessConfig, fly
from l2f_sim.lockstep.metrics import run_metrics, summary
from l2f_sim.lockstep.plans import DEFAULT_DELTA, read_plan_file
from l2f_sim.lockstep.registry import make_method


def is_plan_file(scenario: str) -> bool:
    """Whether ``scenario`` names a plan file (ends in .npz) rather than a generator."""
    return str(scenario).endswith(".npz")


def scenario_plans(scenario: str, seed: int):
    """(plans, delta [m]) of a plan file or a generator spec for ``seed``."""
    if is_plan_file(scenario):
        return read_plan_file(scenario)
    return parse_generator(scenario).plans(seed), DEFAULT_DELTA


def scenario_text(scenario: str) -> str:
    """The scenario as fleet.json names it: the absolute plan file, or the full spec."""
    if is_plan_file(scenario):
        return str(Path(scenario).resolve())
    return parse_generator(scenario).text


@dataclass(frozen=True)
class Job:
    """One fleet run: scenario (plan file or generator spec), method, seed, link, where.

    ``physics``: the PyBullet Crazyflies fly it (:mod:`~l2f_sim.lockstep.vehicles`).
    """

    scenario: str
    method: str
    seed: int
    delay_ms: float
    loss: float
    out: str
    physics: bool = False

    @property
    def name(self) -> str:
        """The run's name in its file names (``seed3``)."""
        return f"seed{self.seed}"


def write_json(path: Path, doc: dict) -> Path:
    """Write ``doc`` as JSON to ``path`` atomically (temporary file, then rename)."""
    return atomic_write_text(path, json.dumps(doc, indent=1, allow_nan=False) + "\n", 0o644)


def _done(job: Job) -> dict | None:
    """The stored result of ``job`` when its flown file and result exist for this job."""
    out = Path(job.out)
    result, flown = out / f"run_{job.name}.json", out / f"flown_{job.name}.npz"
    if not (result.is_file() and flown.is_file()):
        return None
    try:
        doc = json.loads(result.read_text())
    except (OSError, ValueError):
        return None
    return doc["run"] if doc.get("job") == asdict(job) else None


def run_job(job: Job) -> dict:
    """Fly ``job`` (or read its stored result); its fleet.json entry."""
    stored = _done(job)
    if stored is not None:
        return stored
    plans, delta = scenario_plans(job.scenario, job.seed)
    link = {"delay_s": job.delay_ms / 1e3, "loss": job.loss}
    config = HarnessConfig.with_physics(**link) if job.physics else HarnessConfig(**link)
    flown = fly(plans, make_method(job.method), delta, job.seed, config)
    out = Path(job.out)
    flown_name = f"flown_{job.name}.npz"
    atomic_savez(
        out / flown_name,
        {
            "t": flown.t.astype(np.float64),
            "uas_ids": flown.uas_ids.astype(np.int64),
            "positions": flown.positions.astype(np.float64),
            "delta": np.float64(delta),
        },
    )
    entry = {"seed": job.seed, "flown": flown_name, **run_metrics(flown, plans, delta)}
    write_json(out / f"run_{job.name}.json", {"job": asdict(job), "run": entry})
    return entry


def run_jobs(jobs: Sequence[Job], workers: int, label: str = "fleet") -> list[dict]:
    """Every job's entry, in the order of ``jobs``; a pool of ``workers`` processes.

    A tqdm progress bar goes to a terminal only.
    """
    bar = None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), desc=label, unit="run")
    results: list[dict] = []
    try:
        if workers <= 1 or len(jobs) <= 1:
            for job in jobs:
                results.append(run_job(job))
                if bar is not None:
                    bar.update()
        else:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                for entry in pool.map(run_job, jobs):
                    results.append(entry)
                    if bar is not None:
                        bar.update()
    finally:
        if bar is not None:
            bar.close()
    return results


def fleet_document(scenario: str, method: str, delta: float, link: dict, runs: list) -> dict:
    """One method's fleet.json."""
    return {
        "scenario": scenario,
        "method": method,
        "delta": delta,
        **link,
        "runs": runs,
        "summary": summary(runs, delta),
    }


def fleet_campaign(
    scenario: str,
    methods: Sequence[str],
    seeds: int,
    delay_ms: float,
    loss: float,
    out: Path,
    workers: int,
    physics: bool = False,
) -> dict[str, dict]:
    """Fly ``seeds`` runs of every method; method -> its fleet.json (written).

    One method writes ``out/fleet.json``; several write ``out/<method>/fleet.json``.
    """
    delta = scenario_plans(scenario, 0)[1]
    name = scenario_text(scenario)
    dirs = {m: Path(out) if len(methods) == 1 else Path(out) / m for m in methods}
    jobs = [
        Job(name, m, s, float(delay_ms), float(loss), str(dirs[m]), bool(physics))
        for m in methods
        for s in range(seeds)
    ]
    entries = run_jobs(jobs, workers)
    docs = {}
    link = {
        "delay_ms": float(delay_ms),
        "loss": float(loss),
        "vehicles": "physics" if physics else "model",
    }
    for m in methods:
        runs = [e for j, e in zip(jobs, entries, strict=True) if j.method == m]
        docs[m] = fleet_document(name, m, delta, link, runs)
        write_json(dirs[m] / "fleet.json", docs[m])
    return docs
