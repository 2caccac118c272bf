"""Offline evaluation: run a pipeline over every case of a scenario set, collect, summarise.

:func:`evaluate` runs one pipeline (:func:`~l2f_deconflict.registry.make_pipeline`) on
every case, with a tqdm progress bar on stderr, packs the result file's arrays
(:class:`ResultSet`), checks them with the independent verifier
(:mod:`l2f_deconflict.verify`) and summarises the separation rate and the per-case wall
clock (conflict resolution + CA-MPC, as reported by the pipeline, no I/O). :func:`sweep`
does that over policies x rho/delta and writes the paper's Table 1 and the
separation-rate figure through :mod:`l2f_deconflict.report`.
"""

from __future__ import annotations

import sys
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from l2f_core.model import DoubleIntegrator, plan_peaks
from l2f_deconflict.scenario_io import (
    ResultSet,
    ScenarioSet,
    non_conflicting_indices,
    save_results,
)
from l2f_deconflict.verify import VerificationReport, verify_arrays

PAPER_RATIOS = (0.5, 0.95, 1.15)
"""rho/delta values of the paper's Table 1."""


@dataclass(frozen=True)
class EvalSummary:
    """Separation rate and timing of one policy on one scenario set.

    Attributes
    ----------
    policy : str
        Pipeline name.
    n_cases, n_separated : int
        Cases run and cases the project reports separated.
    separation_rate : float
        ``n_separated / n_cases``.
    verified_rate : float
        Fraction the independent verifier accepts.
    n_disagreements : int
        Cases where the project's verdict contradicts the verifier's.
    n_borderline : int
        Cases within the verifier's tolerance of a bound (either verdict agrees).
    rho_over_delta : float or None
        The common ``rho / delta`` of the run (None when radii differ across cases).
    time_mean_s, time_std_s, time_p50_s, time_p99_s, time_max_s : float
        Per-case wall clock statistics [s].
    status_counts : tuple of (str, int)
        Cases per :class:`~l2f_deconflict.l2f.ResolutionStatus` value, sorted by name.
    """

    policy: str
    n_cases: int
    n_separated: int
    separation_rate: float
    verified_rate: float
    n_disagreements: int
    n_borderline: int
    rho_over_delta: float | None
    time_mean_s: float
    time_std_s: float
    time_p50_s: float
    time_p99_s: float
    time_max_s: float
    status_counts: tuple[tuple[str, int], ...]

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["status_counts"] = dict(self.status_counts)
        return d


@dataclass(frozen=True)
class EvalRun:
    """Everything one evaluation produced.

    Attributes
    ----------
    results : ResultSet
        The result file's content.
    summary : EvalSummary
        Rates and timing.
    statuses : tuple of str
        Per-case resolution status values.
    verification : VerificationReport
        The independent verifier's verdicts.
    disagreements : (K,) int array
        Case indices where ``results.separated`` differs from the verifier.
    """

    results: ResultSet
    summary: EvalSummary
    statuses: tuple[str, ...]
    verification: VerificationReport
    disagreements: np.ndarray


@dataclass(frozen=True)
class PlanBounds:
    """How far a scenario set's plans go beyond the bounds a run enforces.

    A UAS that keeps a plan flies its accelerations ``(v_{k+1} - v_k) / dt``; where those
    or the plan's velocities exceed ``u_max`` / ``v_max``, a case in which that UAS keeps
    its plan counts as not separated.

    Attributes
    ----------
    n_cases : int
        Cases with a plan (either UAS) beyond a bound.
    max_speed : float
        Largest planned velocity component over the set [m/s].
    max_accel : float
        Largest planned acceleration component over the set [m/s^2].
    """

    n_cases: int
    max_speed: float
    max_accel: float


def plan_bounds(scenarios: ScenarioSet, u_max: float, v_max: float, tol: float = 1e-6):
    """:class:`PlanBounds` of ``scenarios`` against ``u_max`` [m/s^2] and ``v_max`` [m/s]."""
    v = np.stack([scenarios.x1[..., 3:6], scenarios.x2[..., 3:6]])  # (2, M, N+1, 3)
    speed, accel = (both.max(axis=0) for both in plan_peaks(v, scenarios.dt))
    beyond = (speed > v_max + tol) | (accel > u_max + tol)
    return PlanBounds(int(beyond.sum()), float(speed.max()), float(accel.max()))


def _common_ratio(rho1: np.ndarray, rho2: np.ndarray, delta: float) -> float | None:
    r = np.concatenate([rho1, rho2]) / delta
    return float(r[0]) if np.allclose(r, r[0], rtol=0.0, atol=1e-12) else None


def summarize(
    results: ResultSet,
    verification: VerificationReport,
    statuses: Sequence[str],
    delta: float,
) -> EvalSummary:
    """Summary of a finished run (see :class:`EvalSummary`)."""
    t = results.time_s
    dis = verification.disagreements(results.separated)
    return EvalSummary(
        policy=results.policy,
        n_cases=results.n_cases,
        n_separated=int(np.sum(results.separated)),
        separation_rate=results.separation_rate,
        verified_rate=verification.separation_rate,
        n_disagreements=int(dis.size),
        n_borderline=int(np.sum(verification.borderline)),
        rho_over_delta=_common_ratio(results.rho1, results.rho2, delta),
        time_mean_s=float(np.mean(t)),
        time_std_s=float(np.std(t)),
        time_p50_s=float(np.percentile(t, 50)),
        time_p99_s=float(np.percentile(t, 99)),
        time_max_s=float(np.max(t)),
        status_counts=tuple(sorted(Counter(statuses).items())),
    )


def evaluate(
    scenarios: ScenarioSet,
    policy: str,
    *,
    rho_over_delta: float | None = None,
    limit: int | None = None,
    seed: int | None = None,
    u_max: float = 5.9,
    v_max: float = 2.0,
    progress: bool = True,
    pipeline_options: Mapping | None = None,
    model_path: str | Path | None = None,
) -> EvalRun:
    """Run ``policy`` on every case of ``scenarios``.

    Parameters
    ----------
    scenarios : ScenarioSet
        The cases; every one must be a conflict.
    policy : str
        A pipeline name of :func:`l2f_deconflict.registry.pipeline_names`.
    rho_over_delta : float, optional
        When given, both tube radii of every case become ``rho_over_delta * delta``.
    limit : int, optional
        Run only the first ``limit`` cases.
    seed : int, optional
        Seed of stochastic policies.
    u_max, v_max : float
        Input [m/s^2] and velocity [m/s] bounds on every axis.
    progress : bool
        Show a tqdm progress bar on stderr.
    pipeline_options : mapping, optional
        Extra options of :func:`~l2f_deconflict.registry.make_pipeline`.
    model_path : str or Path, optional
        Model file of a learned pipeline (``lstm*``; default: the shipped model); another
        pipeline refuses it as an unknown option.

    Returns
    -------
    EvalRun

    Raises
    ------
    ValueError
        Unknown policy, bad limit or ratio, or cases that are no conflict (the message
        lists their indices).
    """
    from l2f_deconflict.registry import make_pipeline  # the pipelines are heavy to import

    if limit is not None:
        if int(limit) != limit or limit < 1:
            raise ValueError(f"limit must be an int >= 1, got {limit!r}")
        scenarios = scenarios.subset(slice(0, int(limit)))
    if rho_over_delta is not None:
        scenarios = scenarios.with_rho_over_delta(rho_over_delta)
    bad = non_conflicting_indices(scenarios)
    if bad.size:
        shown = ", ".join(str(i) for i in bad[:20]) + (" ..." if bad.size > 20 else "")
        raise ValueError(
            f"{bad.size} of {scenarios.n_cases} cases are no conflict (no step with "
            f"max|p1 - p2| < delta = {scenarios.delta}): case indices {shown}"
        )
    model = DoubleIntegrator(dt=scenarios.dt, u_max=u_max, v_max=v_max)
    options = dict(pipeline_options or {})
    if model_path is not None:
        options["model_path"] = model_path
    pipeline = make_pipeline(policy, model, seed=seed, **options)
    m, n = scenarios.n_cases, scenarios.n_steps
    p1, p2 = np.empty((m, n + 1, 3)), np.empty((m, n + 1, 3))
    u1, u2 = np.empty((m, n, 3)), np.empty((m, n, 3))
    separated = np.empty(m, dtype=bool)
    time_s = np.empty(m)
    statuses = []
    bar = tqdm(
        range(m), desc=policy, unit="case", disable=not progress, file=sys.stderr, leave=False
    )
    for i in bar:
        r = pipeline.resolve(scenarios.case(i))
        p1[i], p2[i] = r.x1[:, 0:3], r.x2[:, 0:3]
        u1[i], u2[i] = r.u1, r.u2
        separated[i] = bool(r.separated)
        time_s[i] = r.time_s
        statuses.append(r.status.value)
    bar.close()
    results = ResultSet(
        p1=p1, p2=p2, u1=u1, u2=u2, separated=separated, time_s=time_s,
        rho1=scenarios.rho1, rho2=scenarios.rho2,
        u_max=float(np.max(model.u_max)), v_max=float(np.max(model.v_max)), policy=policy,
    )  # fmt: skip
    report = verify_arrays(
        dt=scenarios.dt, delta=scenarios.delta, x1=scenarios.x1, x2=scenarios.x2,
        p1=p1, p2=p2, u1=u1, u2=u2, rho1=results.rho1, rho2=results.rho2,
        u_max=results.u_max, v_max=results.v_max,
    )  # fmt: skip
    summary = summarize(results, report, statuses, scenarios.delta)
    return EvalRun(results, summary, tuple(statuses), report, report.disagreements(separated))


def format_summary_table(summaries: Sequence[EvalSummary]) -> str:
    """Plain-text table: policy, rho/delta, n, separation rate, verified, time stats [ms]."""
    head = (
        f"{'policy':<14} {'rho/delta':>9} {'cases':>6} {'sep.rate':>8} {'verified':>8} "
        f"{'mean ms':>8} {'std ms':>8} {'p50 ms':>8} {'p99 ms':>8}"
    )
    lines = [head, "-" * len(head)]
    for s in summaries:
        ratio = "mixed" if s.rho_over_delta is None else f"{s.rho_over_delta:.3g}"
        lines.append(
            f"{s.policy:<14} {ratio:>9} {s.n_cases:>6} {s.separation_rate:>8.3f} "
            f"{s.verified_rate:>8.3f} {1e3 * s.time_mean_s:>8.2f} {1e3 * s.time_std_s:>8.2f} "
            f"{1e3 * s.time_p50_s:>8.2f} {1e3 * s.time_p99_s:>8.2f}"
        )
    return "\n".join(lines)


@dataclass(frozen=True)
class SweepResult:
    """Output of :func:`sweep`.

    Attributes
    ----------
    summaries : tuple of EvalSummary
        One per (policy, ratio), policy-major.
    ratios : tuple of float
        rho/delta values swept.
    policies : tuple of str
        Policies swept.
    files : dict of str to Path
        ``table_md``, ``table_json``, ``figure`` and one ``result:<policy>:<ratio>`` per run.
    n_disagreements : int
        Verifier disagreements summed over runs.
    """

    summaries: tuple[EvalSummary, ...]
    ratios: tuple[float, ...]
    policies: tuple[str, ...]
    files: dict[str, Path]
    n_disagreements: int


def sweep(
    scenarios: ScenarioSet,
    policies: Sequence[str],
    out_dir,
    *,
    ratios: Sequence[float] = PAPER_RATIOS,
    limit: int | None = None,
    limits: Mapping[str, int] | None = None,
    seed: int | None = None,
    u_max: float = 5.9,
    v_max: float = 2.0,
    progress: bool = True,
    save_result_files: bool = True,
    meta: Mapping | None = None,
    model_path: str | Path | None = None,
) -> SweepResult:
    """Evaluate every policy at every ``rho/delta`` and write Table 1 and the figure.

    Parameters
    ----------
    scenarios : ScenarioSet
        The cases (their own radii are overridden by each ratio).
    policies : sequence of str
        Pipeline names.
    out_dir : str or Path
        Folder for ``table1.md``, ``table1.json``, ``separation_vs_rho.png`` and
        ``results/<policy>_rho<ratio>.npz``.
    ratios : sequence of float
        rho/delta values (default the paper's 0.5, 0.95, 1.15).
    limit : int, optional
        First cases only, for every policy; ``limits`` overrides it per policy (e.g. a
        smaller sample for the MILP).
    seed, u_max, v_max, progress
        As in :func:`evaluate`.
    save_result_files : bool
        Write each run's result file.
    meta : mapping, optional
        Extra fields for the JSON and the markdown header (scenario file, family...).
    model_path : str or Path, optional
        Model file of the learned pipelines among ``policies`` (default: the shipped
        model); the others do not take one.

    Returns
    -------
    SweepResult
    """
    from l2f_deconflict import report
    from l2f_deconflict.registry import LEARNED_PIPELINES

    if not policies:
        raise ValueError("policies must name at least one pipeline")
    ratios = tuple(float(r) for r in ratios)
    if not ratios:
        raise ValueError("ratios must hold at least one rho/delta value")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summaries, files, times = [], {}, {}
    for policy in policies:
        lim = (limits or {}).get(policy, limit)
        for ratio in ratios:
            run = evaluate(
                scenarios,
                policy,
                rho_over_delta=ratio,
                limit=lim,
                seed=seed,
                u_max=u_max,
                v_max=v_max,
                progress=progress,
                model_path=model_path if policy in LEARNED_PIPELINES else None,
            )
            summaries.append(run.summary)
            times.setdefault(policy, []).append(run.results.time_s)
            if save_result_files:
                path = out / "results" / f"{policy}_rho{ratio:g}.npz"
                files[f"result:{policy}:{ratio:g}"] = save_results(path, run.results)
    meta = dict(meta or {})
    meta.setdefault("delta", scenarios.delta)
    meta.setdefault("dt", scenarios.dt)
    meta.setdefault("u_max", u_max)
    meta.setdefault("v_max", v_max)
    pooled = {k: np.concatenate(v) for k, v in times.items()}
    files.update(report.write_table1(summaries, ratios, out, times=pooled, meta=meta))
    return SweepResult(
        tuple(summaries),
        ratios,
        tuple(policies),
        files,
        int(sum(s.n_disagreements for s in summaries)),
    )
