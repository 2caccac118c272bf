"""Planning a whole mission: centralised Fly-by-logic versus independent per-UAS planning.

* :func:`plan_centralised` is the original multi-UAS Fly-by-logic (Pant et al. 2018): one
  NLP over every UAS's waypoints maximising the robustness of the joint mission, pairwise
  separation terms ``G_[0,T] |p_j - p_j'|_inf >= delta`` included.
* :func:`plan_independent` is the paper's Problem 1 (Sec. "UAS planning with STL
  specifications"): each UAS maximises the robustness of its own ``phi_j`` only, in
  parallel worker processes; conflicts between the plans are left to online collision
  avoidance and reported here (Definition 1).

Both return a :class:`FleetPlan` whose ``rho[j]`` is the exact robustness of UAS ``j``'s own
formula ``phi_j`` (its tube radius), so the two modes are comparable.
"""

from __future__ import annotations

import time
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass, replace
from enum import Enum
from itertools import combinations

import numpy as np

from l2f_core.geometry import in_conflict, separation_inf
from l2f_planner.fly_by_logic import (
    PlannerConfig,
    PlanResult,
    PlanStatus,
    plan_uas,
    solve_fly_by_logic,
)
from l2f_planner.mission import Mission
from l2f_planner.robustness import robustness


class PlanningMode(Enum):
    """How a mission was planned."""

    CENTRALISED = "centralised"
    INDEPENDENT = "independent"


@dataclass(frozen=True, eq=False)
class FleetPlan:
    """Plans of every UAS of a mission.

    Attributes
    ----------
    mode : PlanningMode
    dt : float
        Sampling time [s].
    delta : float
        Pairwise separation of the mission [m].
    uas_ids : (U,) int64 array
    positions, velocities, accelerations : (U, N+1, 3) arrays [m, m/s, m/s^2, ENU]
    rho : (U,) array
        Exact robustness of each UAS's own formula = its tube radius [m].
    rho_mission : float
        Exact robustness of the joint mission, separation included [m].
    statuses : tuple of U PlanStatus
        Per UAS, from its own ``rho``; in centralised mode a solver failure applies to all.
    plan_time_s : (U,) array
        Planning wall-clock per UAS [s]: its own solve (independent) or the joint solve
        (centralised, the same figure for every UAS). Excludes the one-off NLP build.
    plan_cpu_s : (U,) array
        CPU time of the same solves [s] (insensitive to other processes' load).
    ipopt_time_s : (U,) array
        Wall-clock inside IPOPT within ``plan_time_s`` [s]; the rest is per-call set-up
        (guesses, screening, checks).
    build_time_s : float
        NLP build time spent in this call (0 when cached) [s], max over workers.
    wall_time_s : float
        Wall-clock of the whole call, process start-up and builds included [s].
    iterations : (U,) int array
        IPOPT iterations of the chosen start (the joint solve's in centralised mode).
    conflicts : tuple of (id, id) pairs
        UAS pairs in conflict (Definition 1: some step closer than delta, inf-norm).
    min_separation_m : float
        Smallest pairwise inf-norm distance over all steps [m] (inf for one UAS).
    """

    mode: PlanningMode
    dt: float
    delta: float
    uas_ids: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    rho: np.ndarray
    rho_mission: float
    statuses: tuple[PlanStatus, ...]
    plan_time_s: np.ndarray
    plan_cpu_s: np.ndarray
    ipopt_time_s: np.ndarray
    build_time_s: float
    wall_time_s: float
    iterations: np.ndarray
    conflicts: tuple[tuple[int, int], ...]
    min_separation_m: float

    @property
    def all_satisfied(self) -> bool:
        """Every UAS meets its own mission (rho > 0)."""
        return all(s is PlanStatus.SATISFIED for s in self.statuses)

    def meets_assumption1(self) -> np.ndarray:
        """(U,) bool: ``rho_j >= delta / 2`` (Assumption 1 of the paper)."""
        return np.asarray([s is PlanStatus.SATISFIED for s in self.statuses]) & (
            self.rho >= 0.5 * self.delta
        )


def conflict_pairs(positions: np.ndarray, uas_ids, delta: float) -> tuple[tuple[int, int], ...]:
    """Pairs of ids whose trajectories, (U, N+1, 3) [m], conflict (Definition 1)."""
    ids = [int(i) for i in uas_ids]
    return tuple(
        (ids[a], ids[b])
        for a, b in combinations(range(len(ids)), 2)
        if in_conflict(positions[a], positions[b], delta)
    )


def _min_separation(positions: np.ndarray) -> float:
    pairs = list(combinations(range(positions.shape[0]), 2))
    if not pairs:
        return float("inf")
    return float(min(separation_inf(positions[a], positions[b]).min() for a, b in pairs))


def _status(rho: float) -> PlanStatus:
    return PlanStatus.SATISFIED if rho > 0.0 else PlanStatus.NOT_SATISFIED


def _with_stop(config: PlannerConfig | None, mission: Mission, stop_at_assumption1: bool):
    config = config or PlannerConfig()
    if stop_at_assumption1 and config.stop_rho is None:
        config = replace(config, stop_rho=0.5 * mission.delta)
    return config


def plan_centralised(
    mission: Mission,
    config: PlannerConfig | None = None,
    seed: int = 0,
    stop_at_assumption1: bool = True,
) -> FleetPlan:
    """Fly-by-logic: one NLP over all UAS with pairwise separation terms.

    Parameters
    ----------
    mission : Mission
    config : PlannerConfig, optional
    seed : int
        Seeds the noisy starts (UAS ``j`` draws from ``default_rng([seed, j])``).
    stop_at_assumption1 : bool
        Unless ``config.stop_rho`` is set, skip further starts once the joint robustness
        reaches ``delta / 2``.
    """
    t0 = time.perf_counter()
    config = _with_stop(config, mission, stop_at_assumption1)
    joint = mission.joint_formula(separation=True)
    sol = solve_fly_by_logic(
        joint,
        mission.initial_states(),
        n_steps=mission.n_steps,
        dt=mission.dt,
        limits=mission.limits,
        config=config,
        seed=seed,
    )
    p = sol.positions
    rho = np.array([robustness(u.formula, p[j]) for j, u in enumerate(mission.uas)])
    if sol.status is PlanStatus.SOLVER_FAILED:
        statuses = (PlanStatus.SOLVER_FAILED,) * len(rho)
    else:
        statuses = tuple(_status(r) for r in rho)
    u = len(mission.uas)
    return FleetPlan(
        mode=PlanningMode.CENTRALISED,
        dt=mission.dt,
        delta=mission.delta,
        uas_ids=mission.uas_ids,
        positions=p,
        velocities=sol.velocities,
        accelerations=sol.accelerations,
        rho=rho,
        rho_mission=sol.rho,
        statuses=statuses,
        plan_time_s=np.full(u, sol.solve_time_s),
        plan_cpu_s=np.full(u, sol.solve_cpu_s),
        ipopt_time_s=np.full(u, sol.ipopt_time_s),
        build_time_s=sol.build_time_s,
        wall_time_s=time.perf_counter() - t0,
        iterations=np.full(u, sol.iterations),
        conflicts=conflict_pairs(p, mission.uas_ids, mission.delta),
        min_separation_m=_min_separation(p),
    )


def _plan_one(args) -> PlanResult:
    """Worker entry point (top level, so that it pickles)."""
    uas, n_steps, dt, limits, config, seed, key = args
    return plan_uas(
        uas.formula,
        uas.position0,
        uas.velocity0,
        n_steps=n_steps,
        dt=dt,
        limits=limits,
        config=config,
        seed=seed,
        key=key,
    )


def plan_independent(
    mission: Mission,
    config: PlannerConfig | None = None,
    seed: int = 0,
    workers: int = 2,
    executor: Executor | None = None,
    stop_at_assumption1: bool = True,
) -> FleetPlan:
    """Each UAS plans for its own formula, in parallel processes (Problem 1).

    Parameters
    ----------
    mission : Mission
    config : PlannerConfig, optional
    seed : int
        UAS ``j`` draws its starts from ``default_rng([seed, j])``, as in centralised mode.
    workers : int
        Worker processes when no ``executor`` is given; 1 plans in this process.
    executor : concurrent.futures.Executor, optional
        Re-used pool (its workers keep their compiled NLPs between calls).
    stop_at_assumption1 : bool
        Unless ``config.stop_rho`` is set, a UAS skips further starts once its
        robustness reaches ``delta / 2``.
    """
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an int >= 1, got {workers!r}")
    t0 = time.perf_counter()
    config = _with_stop(config, mission, stop_at_assumption1)
    jobs = [
        (u, mission.n_steps, mission.dt, mission.limits, config, seed, j)
        for j, u in enumerate(mission.uas)
    ]
    if executor is not None:
        results = list(executor.map(_plan_one, jobs))
    elif workers == 1:
        results = [_plan_one(job) for job in jobs]
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            results = list(pool.map(_plan_one, jobs))
    p = np.stack([r.positions for r in results])
    joint = mission.joint_formula(separation=True)
    return FleetPlan(
        mode=PlanningMode.INDEPENDENT,
        dt=mission.dt,
        delta=mission.delta,
        uas_ids=mission.uas_ids,
        positions=p,
        velocities=np.stack([r.velocities for r in results]),
        accelerations=np.stack([r.accelerations for r in results]),
        rho=np.array([r.rho for r in results]),
        rho_mission=float(robustness(joint, p)),
        statuses=tuple(r.status for r in results),
        plan_time_s=np.array([r.solve_time_s for r in results]),
        plan_cpu_s=np.array([r.solve_cpu_s for r in results]),
        ipopt_time_s=np.array([r.ipopt_time_s for r in results]),
        build_time_s=max(r.build_time_s for r in results),
        wall_time_s=time.perf_counter() - t0,
        iterations=np.array([r.iterations for r in results]),
        conflicts=conflict_pairs(p, mission.uas_ids, mission.delta),
        min_separation_m=_min_separation(p),
    )
