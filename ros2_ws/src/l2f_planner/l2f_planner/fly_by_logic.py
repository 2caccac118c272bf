"""Fly-by-logic trajectory optimiser (Pant et al., ICCPS 2018) with CasADi + IPOPT.

Decision variables: ``M`` waypoints per UAS, reached at fixed steps (one every
``waypoint_period_s``) and joined by free-end jerk-minimising segments, the last of which
arrives at rest (zero velocity and acceleration, ``PlannerConfig.end_at_rest``) so that a
UAS hovers where its plan ends (:mod:`l2f_planner.spline_map`); positions, velocities and
accelerations are linear in the waypoints. The NLP is::

    maximise    smooth robustness  rho~_phi(p(w))          (log-sum-exp, Pant et al. 2017)
    subject to  |v_{j,k,i}| <= v_max,
                |(v_{j,k+1,i} - v_{j,k,i}) / dt| <= a_max      for all UAS j, steps k, axes i

The second row bounds the input ``u_k`` that the deconfliction model's UAS flies to keep
its plan (:meth:`l2f_core.model.DoubleIntegrator.plan_inputs`), which is what
"flyable" means there; ``PlannerConfig.bound_spline_acceleration`` adds
``|a_{j,k,i}| <= a_max`` on the spline's own sampled acceleration as well (more rows, a
slower solve). All rows are linear and tightened by ``limit_margin`` so IPOPT's
tolerances cannot break them. The result reports the *exact* robustness of the best start.

The NLP is compiled once per formula *skeleton* (the formula with its boxes lifted into
parameters, :func:`l2f_planner.stl.lift_boxes`), horizon, waypoint steps, limits and
solver settings, and re-used with new initial states, boxes and initial guesses: the
per-UAS problems of one mission typically share a single compiled solver. Its objective
merges nested soft operators into single log-sum-exps whose shifts are parameters set per
start (:func:`l2f_planner.smooth.smooth_robustness_casadi_shifted`): the same value with a
Hessian about a third as long as ``casadi.logsumexp``'s.

Starts: the first guess is the least-squares spline fit of a path flying straight to the
regions the mission must visit (:func:`first_guess`); noisy copies are screened by exact
robustness, and a guess that flies through a no-fly box gets detours round each of its
faces (:func:`detour_guesses`), tried as the second start by default (:class:`DetourMode`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from enum import Enum

import casadi as ca
import numpy as np

from l2f_core.model import DoubleIntegrator
from l2f_planner.robustness import robustness
from l2f_planner.smooth import smooth_robustness_casadi_shifted
from l2f_planner.spline_map import WaypointSplineMap, waypoint_steps_for
from l2f_planner.stl import (
    Always,
    Eventually,
    Formula,
    InBox,
    Not,
    agents,
    lift_boxes,
)

_DEFAULT_MODEL = DoubleIntegrator()


class DetourMode(Enum):
    """How obstacle detours (:func:`detour_guesses`) enter the optimiser's starts."""

    RANKED = "ranked"
    """Ranked with the other guesses: the best start wins (fewest iterations)."""
    FALLBACK = "fallback"
    """The best detour is the second start, run only if the first (the best guess without
    detours) misses ``stop_rho``: plans stay as without detours where those succeed."""
    OFF = "off"
    """No detours."""


class PlanStatus(Enum):
    """Outcome of a planning call."""

    SATISFIED = "satisfied"
    """Exact robustness > 0: the plan meets its mission (Theorem 1)."""
    NOT_SATISFIED = "not_satisfied"
    """Exact robustness <= 0: the best plan found violates the mission (or is inconclusive)."""
    SOLVER_FAILED = "solver_failed"
    """No start gave a finite plan within the kinematic limits."""


@dataclass(frozen=True)
class KinematicLimits:
    """Per-axis bounds the plans must respect (those of the deconfliction model).

    Attributes
    ----------
    v_max : float
        ``|v_i| <= v_max`` [m/s] on every axis, > 0.
    a_max : float
        ``|a_i| <= a_max`` [m/s^2] on every axis, > 0.
    """

    v_max: float = float(_DEFAULT_MODEL.v_max.max())
    a_max: float = float(_DEFAULT_MODEL.u_max.max())

    def __post_init__(self) -> None:
        for name in ("v_max", "a_max"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
            object.__setattr__(self, name, float(v))


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of the Fly-by-logic optimiser.

    Attributes
    ----------
    sharpness : float
        Log-sum-exp sharpness ``k`` [1/m] of the smooth robustness, > 0.
    waypoint_period_s : float
        Time between waypoints [s], a positive multiple of the mission's ``dt``.
    n_starts : int
        Optimiser starts, >= 1, taken from the best-ranked initial guesses.
    n_candidates : int
        Noisy initial guesses screened per call, >= 0. The first guess flies straight
        towards the regions the mission must eventually visit (:func:`first_guess`); the
        candidates add seeded Gaussian noise to its waypoints. All are ranked by their
        exact robustness (cheap, vectorised; the first guess wins ties) and IPOPT starts
        from the best ``n_starts``. Screening moves the start off saddles such as a
        straight line through the middle of an obstacle. 0 turns screening off (plain
        multi-start: the first guess, then ``n_starts - 1`` noisy ones in seed order).
    guess_noise_m : float
        Standard deviation of that noise [m], >= 0.
    detours : DetourMode
        How obstacle detours (:func:`detour_guesses`) are used; only when
        ``n_candidates > 0``.
    detour_margin_m : float
        Clearance [m], > 0, of those detours.
    stop_rho : float or None
        Skip the remaining starts once a plan reaches this exact robustness [m].
    tie_tolerance_m : float
        Plans within this exact robustness [m] of the best count as tied; the earliest
        start among them wins (keeps results deterministic and close to the guess).
    max_iter : int
        IPOPT iteration limit per start.
    tol : float
        IPOPT convergence tolerance.
    limit_margin : float
        Relative tightening of the kinematic limits in the NLP, in [0, 0.1).
    bound_spline_acceleration : bool
        Also bound the sampled spline acceleration (see the module docstring).
    end_at_rest : bool
        The last segment arrives at the last waypoint with zero velocity and acceleration
        (:func:`l2f_planner.spline_map.rest_end_spline`), so a UAS hovers where its plan
        ends; ``False`` leaves the last segment free-end (it flies on).
    ipopt_options : tuple of (name, value) pairs
        Extra IPOPT options (without the ``ipopt.`` prefix), applied last.
    """

    sharpness: float = 10.0
    waypoint_period_s: float = 1.0
    n_starts: int = 3
    n_candidates: int = 16
    guess_noise_m: float = 0.3
    detours: DetourMode = DetourMode.FALLBACK
    detour_margin_m: float = 0.25
    stop_rho: float | None = None
    tie_tolerance_m: float = 1e-3
    max_iter: int = 100
    tol: float = 1e-5
    limit_margin: float = 1e-3
    bound_spline_acceleration: bool = False
    end_at_rest: bool = True
    ipopt_options: tuple = ()

    def __post_init__(self) -> None:
        checks = {
            "sharpness": math.isfinite(self.sharpness) and self.sharpness > 0,
            "waypoint_period_s": math.isfinite(self.waypoint_period_s)
            and self.waypoint_period_s > 0,
            "n_starts": isinstance(self.n_starts, int) and self.n_starts >= 1,
            "n_candidates": isinstance(self.n_candidates, int) and self.n_candidates >= 0,
            "guess_noise_m": math.isfinite(self.guess_noise_m) and self.guess_noise_m >= 0,
            "detour_margin_m": math.isfinite(self.detour_margin_m) and self.detour_margin_m > 0,
            "tie_tolerance_m": math.isfinite(self.tie_tolerance_m) and self.tie_tolerance_m >= 0,
            "max_iter": isinstance(self.max_iter, int) and self.max_iter >= 1,
            "tol": math.isfinite(self.tol) and self.tol > 0,
            "limit_margin": 0.0 <= self.limit_margin < 0.1,
        }
        for name, ok in checks.items():
            if not ok:
                raise ValueError(f"{name} is out of range, got {getattr(self, name)!r}")
        if not isinstance(self.detours, DetourMode):
            raise ValueError(f"detours must be a DetourMode, got {self.detours!r}")
        if self.stop_rho is not None and not math.isfinite(self.stop_rho):
            raise ValueError(f"stop_rho must be finite or None, got {self.stop_rho!r}")


@dataclass(frozen=True, eq=False)
class JointSolution:
    """Best plan of one optimiser call for ``U`` UAS planned together.

    Attributes
    ----------
    status : PlanStatus
    positions, velocities, accelerations : (U, N+1, 3) arrays [m, m/s, m/s^2, ENU]
    waypoints : (U, M, 3) array [m]
    rho : float
        Exact robustness of the formula planned for [m].
    rho_smooth : float
        Smooth robustness the optimiser reached [m].
    solve_time_s : float
        Wall-clock of this call after the NLP lookup: guesses, screening and all starts,
        excluding the one-off NLP build [s].
    solve_cpu_s : float
        CPU time of this process over the same span [s] (insensitive to other load).
    ipopt_time_s : float
        Wall-clock inside the IPOPT calls of all starts [s]; the rest of ``solve_time_s``
        is this call's set-up (first guess, detours, screening, shifts, checks).
    build_time_s : float
        Wall-clock of building the NLP in this call, 0 when it came from the cache [s].
    iterations : int
        IPOPT iterations of the chosen start.
    total_iterations : int
        IPOPT iterations over every start run.
    starts_run : int
    best_start : int
    solver_status : str
        IPOPT's return status of the chosen start.
    """

    status: PlanStatus
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    waypoints: np.ndarray
    rho: float
    rho_smooth: float
    solve_time_s: float
    solve_cpu_s: float
    ipopt_time_s: float
    build_time_s: float
    iterations: int
    total_iterations: int
    starts_run: int
    best_start: int
    solver_status: str


@dataclass(frozen=True, eq=False)
class PlanResult:
    """Plan for one UAS (see :class:`JointSolution` for the fields).

    Attributes
    ----------
    positions, velocities, accelerations : (N+1, 3) arrays [m, m/s, m/s^2, ENU]
    waypoints : (M, 3) array [m]
    rho : float
        Exact robustness of the UAS's mission = radius of its robustness tube [m].
    """

    status: PlanStatus
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    waypoints: np.ndarray
    rho: float
    rho_smooth: float
    solve_time_s: float
    solve_cpu_s: float
    ipopt_time_s: float
    build_time_s: float
    iterations: int
    total_iterations: int
    starts_run: int
    best_start: int
    solver_status: str

    @classmethod
    def from_joint(cls, sol: JointSolution) -> PlanResult:
        """Single-UAS view of a one-agent :class:`JointSolution`."""
        if sol.positions.shape[0] != 1:
            raise ValueError(f"expected a 1-UAS solution, got {sol.positions.shape[0]} UAS")
        d = {k: getattr(sol, k) for k in sol.__dataclass_fields__}
        for k in ("positions", "velocities", "accelerations", "waypoints"):
            d[k] = d[k][0]
        return cls(**d)

    def meets_assumption1(self, delta: float) -> bool:
        """Assumption 1 of the paper: tube radius ``rho >= delta / 2``."""
        return self.status is PlanStatus.SATISFIED and self.rho >= 0.5 * delta


@dataclass(frozen=True, eq=False)
class _Compiled:
    solver: ca.Function
    shifts: ca.Function
    spline: WaypointSplineMap
    n_agents: int
    n_slots: int
    lbg: np.ndarray
    ubg: np.ndarray
    build_time_s: float
    limits: KinematicLimits = field(default_factory=KinematicLimits)


_CACHE: dict[tuple, _Compiled] = {}


def clear_cache() -> None:
    """Forget every compiled NLP (the next call rebuilds)."""
    _CACHE.clear()


def _period_steps(config: PlannerConfig, dt: float) -> int:
    q = config.waypoint_period_s / dt
    steps = int(round(q))
    if steps < 1 or abs(steps - q) > 1e-6 * max(1.0, q):
        raise ValueError(
            f"waypoint_period_s {config.waypoint_period_s!r} is not a positive multiple of "
            f"dt {dt!r}"
        )
    return steps


def _build(skeleton, n_agents, n_slots, spline, limits, config) -> _Compiled:
    t0 = time.perf_counter()
    m, dt = spline.n_waypoints, spline.dt
    x = ca.SX.sym("w", n_agents * 3 * m)
    s = ca.SX.sym("s", n_agents * 9)
    b = ca.SX.sym("b", n_slots * 6)
    pw, ps = ca.DM(spline.Pw), ca.DM(spline.Ps)
    vw, vs = ca.DM(spline.Vw), ca.DM(spline.Vs)
    aw, as_ = ca.DM(spline.Aw), ca.DM(spline.As)
    positions, g, lbg, ubg = [], [], [], []
    scale = 1.0 - config.limit_margin
    n = spline.n_steps
    for j in range(n_agents):
        cols = []
        for i in range(3):
            w_ji = x[(3 * j + i) * m : (3 * j + i + 1) * m]
            s_ji = s[(3 * j + i) * 3 : (3 * j + i + 1) * 3]
            cols.append(pw @ w_ji + ps @ s_ji)
            v = vw @ w_ji + vs @ s_ji
            a = aw @ w_ji + as_ @ s_ji
            # v_0 and a_0 are the given initial state: only later samples are constrained.
            rows = [v[1:], (v[1:] - v[:-1]) / dt]
            bounds = [limits.v_max, limits.a_max]
            if config.bound_spline_acceleration:
                rows.append(a[1:])
                bounds.append(limits.a_max)
            for r, bound in zip(rows, bounds):
                g.append(r)
                lbg.append(np.full(n, -bound * scale))
                ubg.append(np.full(n, bound * scale))
        positions.append(ca.horzcat(*cols))

    def boxes(node):
        o = 6 * node.slot
        return [b[o + i] for i in range(3)], [b[o + 3 + i] for i in range(3)]

    rho, c, c_values = smooth_robustness_casadi_shifted(
        skeleton, positions, boxes, config.sharpness
    )
    shifts = ca.Function("shifts", [x, ca.vertcat(s, b)], [c_values])
    nlp = {"x": x, "p": ca.vertcat(s, b, c), "f": -rho, "g": ca.vertcat(*g)}
    opts = {
        "print_time": False,
        "error_on_fail": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.max_iter": config.max_iter,
        "ipopt.tol": config.tol,
        "ipopt.acceptable_tol": 1e-3,
        "ipopt.acceptable_iter": 5,
        # every constraint is linear in the waypoints
        "ipopt.jac_d_constant": "yes",
        "ipopt.jac_c_constant": "yes",
        # MUMPS' own scaling costs more than it helps on these tiny KKT systems (about 20 %
        # of the solve time here, same iterates)
        "ipopt.mumps_permuting_scaling": 0,
        "ipopt.mumps_scaling": 0,
    }
    opts.update({f"ipopt.{k}": v for k, v in config.ipopt_options})
    solver = ca.nlpsol("fly_by_logic", "ipopt", nlp, opts)
    return _Compiled(
        solver,
        shifts,
        spline,
        n_agents,
        n_slots,
        np.concatenate(lbg),
        np.concatenate(ubg),
        time.perf_counter() - t0,
        limits,
    )


def _compiled(formula, n_agents, n_steps, dt, limits, config) -> tuple[_Compiled, tuple, bool]:
    """The compiled NLP for this formula's skeleton (from the cache when possible)."""
    skeleton, boxes = lift_boxes(formula)
    steps = waypoint_steps_for(n_steps, _period_steps(config, dt))
    key = (
        skeleton,
        n_agents,
        float(dt),
        steps,
        limits,
        config.sharpness,
        config.max_iter,
        config.tol,
        config.limit_margin,
        config.bound_spline_acceleration,
        config.end_at_rest,
        tuple(config.ipopt_options),
    )
    hit = key in _CACHE
    if not hit:
        spline = WaypointSplineMap.build(dt, steps, end_at_rest=config.end_at_rest)
        _CACHE[key] = _build(skeleton, n_agents, len(boxes), spline, limits, config)
    return _CACHE[key], boxes, hit


def reach_targets(formula: Formula, agent: int) -> list[tuple[float, np.ndarray]]:
    """Regions ``agent`` must eventually be in: ``(step, box centre)``, sorted by step.

    Heuristic for the first guess: a positive ``InBox`` under ``F_[a,b]`` is placed at
    ``a + 0.75 (b - a)`` steps after its enclosing offsets.
    """
    out: list[tuple[float, np.ndarray]] = []

    def visit(f: Formula, offset: float, positive: bool, under_eventually: bool) -> None:
        if isinstance(f, InBox):
            if positive and under_eventually and f.agent == agent:
                out.append((offset, f.box.centre))
        elif isinstance(f, Not):
            visit(f.arg, offset, not positive, under_eventually)
        elif isinstance(f, Eventually):
            visit(f.arg, offset + f.a + 0.75 * (f.b - f.a), positive, True)
        elif isinstance(f, Always):
            visit(f.arg, offset + f.a, positive, under_eventually)
        else:
            for c in f.children():
                visit(c, offset, positive, under_eventually)

    visit(formula, 0.0, True, False)
    return sorted(out, key=lambda tc: tc[0])


def first_guess(formula: Formula, agent: int, state0: np.ndarray, spline: WaypointSplineMap):
    """(M, 3) waypoints flying from ``state0`` through :func:`reach_targets` in time.

    The desired path runs piecewise linearly from ``p0`` to each target at its step and
    stays at the last; the waypoints are its least-squares fit
    (:meth:`WaypointSplineMap.fit`), which follows it smoothly where interpolating the
    waypoints themselves would make the chained segments overshoot.

    Parameters
    ----------
    state0 : (3, 3) array
        Rows ``p0`` [m], ``v0`` [m/s], ``a0`` [m/s^2].
    """
    state0 = np.asarray(state0, dtype=float)
    targets = reach_targets(formula, agent)
    times = np.array([0.0] + [min(t, spline.n_steps) for t, _ in targets])
    points = np.vstack([state0[0]] + [c for _, c in targets])
    order = np.argsort(times, kind="stable")
    times, points = times[order], points[order]
    steps = np.arange(spline.n_steps + 1, dtype=float)
    path = np.column_stack([np.interp(steps, times, points[:, i]) for i in range(3)])
    return spline.fit(path, state0)


def avoid_boxes(formula: Formula, agent: int) -> list:
    """Boxes ``agent`` must stay out of: ``InBox`` predicates under an odd number of ``Not``."""
    out: list = []

    def visit(f: Formula, positive: bool) -> None:
        if isinstance(f, InBox):
            if not positive and f.agent == agent and f.box not in out:
                out.append(f.box)
        elif isinstance(f, Not):
            visit(f.arg, not positive)
        else:
            for c in f.children():
                visit(c, positive)

    visit(formula, True)
    return out


def detour_guesses(
    formula: Formula, agent: int, guess: np.ndarray, state0: np.ndarray, spline, margin: float
) -> list[np.ndarray]:
    """Variants of ``guess`` (M, 3) [m] that pass an obstacle it flies through.

    For every box of :func:`avoid_boxes` that the sampled ``guess`` comes within ``margin``
    [m] of, and every face of that box, a via point is placed ``margin`` beyond that face at
    the middle of that stretch (over a wall, around either side, ...); the variant's
    waypoints are the least-squares fit of the spline to the guess's path re-routed
    piecewise linearly through the via point. :func:`_ranked_guesses` ranks them.
    """
    p, _, _ = spline.sample(guess, state0)
    n = p.shape[0] - 1
    out = []
    for box in avoid_boxes(formula, agent):
        near = np.flatnonzero(box.signed_distance(p) > -margin)
        if near.size == 0:
            continue
        k_in, k_out = int(near[0]), int(near[-1])
        k_mid = (k_in + k_out) // 2
        # the spline has few waypoints: leave the path at the start and rejoin it as long
        # after the via point as that is after the start
        k_a, k_b = 0, min(n, 2 * k_mid)
        for axis in range(3):
            for value in (box.lo[axis] - margin, box.hi[axis] + margin):
                via = p[k_mid].copy()
                via[axis] = value
                knots = np.array([k_a, k_mid, k_b], dtype=float)
                pts = np.stack([p[k_a], via, p[k_b]])
                path = p.copy()
                seg = np.arange(k_a, k_b + 1)
                for i in range(3):
                    path[seg, i] = np.interp(seg, knots, pts[:, i])
                out.append(spline.fit(path, state0))
    return out


def _ranked_guesses(formula, base, s0, spline, rngs, config) -> list[np.ndarray]:
    """Initial guesses of the starts, best first.

    The first guess and ``max(n_candidates, n_starts - 1)`` noisy copies; with
    ``n_candidates > 0`` they are ranked by exact robustness, with 0 they keep their order
    (plain seeded multi-start). Obstacle detours (:func:`detour_guesses`, one UAS at a time
    and every UAS through the same face) join the ranking or provide the second start, as
    ``config.detours`` says.
    """
    n_noisy = max(config.n_candidates, config.n_starts - 1)
    noise = [
        np.stack(
            [
                config.guess_noise_m * rng.standard_normal(base[j].shape)
                for j, rng in enumerate(rngs)
            ]
        )
        for _ in range(n_noisy)
    ]
    noisy = [base + e for e in noise]
    if config.n_candidates == 0:
        return ([base] + noisy)[: config.n_starts]
    cands = np.stack([base] + noisy)  # (C, U, M, 3)
    ranked = _rank(formula, cands, s0, spline, config)
    if config.detours is DetourMode.OFF:
        return ranked[: config.n_starts]
    detours = []
    per_agent = [
        detour_guesses(formula, j, base[j], s0[j], spline, config.detour_margin_m)
        for j in range(base.shape[0])
    ]
    for j, variants in enumerate(per_agent):
        for g in variants:
            c = base.copy()
            c[j] = g
            detours.append(c)
    if base.shape[0] > 1:
        n_common = min((len(v) for v in per_agent if v), default=0)
        for d in range(n_common):
            c = base.copy()
            for j, variants in enumerate(per_agent):
                if variants:
                    c[j] = variants[d]
            detours.append(c)
    if not detours:
        return ranked[: config.n_starts]
    if config.detours is DetourMode.RANKED:
        # the first guess still wins ties
        both = np.stack([base] + detours + noisy)
        return _rank(formula, both, s0, spline, config)[: config.n_starts]
    best_detour = _rank(formula, np.stack(detours), s0, spline, config)[0]
    return (ranked[:1] + [best_detour] + ranked[1:])[: config.n_starts]


def _rank(formula, cands, s0, spline, config) -> list[np.ndarray]:
    """``cands`` (C, U, M, 3) sorted by exact robustness, best first (earlier wins ties)."""
    p, _, _ = spline.sample(cands, s0[None])
    rho = np.atleast_1d(robustness(formula, p))
    # Stable sort on rho rounded to the tie tolerance.
    q = max(config.tie_tolerance_m, 1e-12)
    order = np.argsort(-np.floor(rho / q), kind="stable")
    return [cands[i] for i in order]


def _state0(initial_states) -> np.ndarray:
    s = np.asarray(initial_states, dtype=float)
    if s.ndim != 3 or s.shape[1] not in (2, 3) or s.shape[2] != 3:
        raise ValueError(
            f"initial_states must be (U, 2, 3) [p0; v0] or (U, 3, 3) [p0; v0; a0], "
            f"got shape {s.shape}"
        )
    if not np.all(np.isfinite(s)):
        raise ValueError("initial_states must be finite, got NaN or inf")
    if s.shape[1] == 2:
        s = np.concatenate([s, np.zeros((s.shape[0], 1, 3))], axis=1)
    return s


def solve_fly_by_logic(
    formula: Formula,
    initial_states,
    *,
    n_steps: int,
    dt: float,
    limits: KinematicLimits | None = None,
    config: PlannerConfig | None = None,
    seed: int = 0,
    agent_keys=None,
) -> JointSolution:
    """Maximise the robustness of ``formula`` over the waypoints of ``U`` UAS.

    Parameters
    ----------
    formula : Formula
        Reads agents ``0..U-1``; ``hrz(formula) <= n_steps``.
    initial_states : (U, 2, 3) or (U, 3, 3) array
        Rows ``p0`` [m], ``v0`` [m/s] (, ``a0`` [m/s^2], default 0) of each UAS.
    n_steps : int
        Horizon ``N`` [steps].
    dt : float
        Sampling time [s].
    limits : KinematicLimits, optional
        Default: the deconfliction model's (2 m/s, 5.9 m/s^2).
    config : PlannerConfig, optional
    seed : int
        Seeds the noisy starts; agent ``j`` draws from ``default_rng([seed, agent_keys[j]])``.
    agent_keys : sequence of U ints, optional
        Per-UAS keys of those generators (default ``0..U-1``), so that a UAS planned alone
        gets the same guesses as in a joint plan.

    Returns
    -------
    JointSolution
        ``status`` says whether the mission is met; an unsatisfiable mission is a status.
    """
    limits = limits or KinematicLimits()
    config = config or PlannerConfig()
    s0 = _state0(initial_states)
    u = s0.shape[0]
    if not isinstance(n_steps, int | np.integer) or n_steps < 1:
        raise ValueError(f"n_steps must be an int >= 1, got {n_steps!r}")
    if formula.horizon > n_steps:
        raise ValueError(f"formula horizon {formula.horizon} exceeds n_steps {n_steps}")
    used = agents(formula)
    if used and max(used) >= u:
        raise ValueError(f"formula reads agent {max(used)} but initial_states hold {u} UAS")
    v_excess = np.abs(s0[:, 1]).max() - limits.v_max
    if v_excess > 1e-9:
        raise ValueError(f"initial velocity exceeds v_max={limits.v_max} by {v_excess:.3g} m/s")
    keys = list(range(u)) if agent_keys is None else [int(k) for k in agent_keys]
    if len(keys) != u:
        raise ValueError(f"agent_keys must hold {u} ints, got {agent_keys!r}")

    comp, boxes, hit = _compiled(formula, u, int(n_steps), dt, limits, config)
    t0, c0 = time.perf_counter(), time.process_time()  # set-up and solve, not the build
    spline = comp.spline
    params = np.concatenate(
        [s0.transpose(0, 2, 1).ravel()]  # agent, axis, (p0, v0, a0)
        + [np.concatenate([bx.lo, bx.hi]) for bx in boxes]
    )
    base = np.stack([first_guess(formula, j, s0[j], spline) for j in range(u)])
    rngs = [np.random.default_rng([int(seed), k]) for k in keys]
    guesses = _ranked_guesses(formula, base, s0, spline, rngs, config)
    best, total_iter, runs, t_ipopt = None, 0, 0, 0.0
    tol_v = limits.v_max + 1e-6
    tol_a = limits.a_max + 1e-6
    for start, guess in enumerate(guesses):
        runs += 1
        x0 = guess.transpose(0, 2, 1).ravel()
        # the log-sum-exp shifts: the maxima at this start (see smooth_robustness_casadi_shifted)
        p_all = np.concatenate([params, np.asarray(comp.shifts(x0, params)).ravel()])
        t_call = time.perf_counter()
        try:
            out = comp.solver(x0=x0, p=p_all, lbg=comp.lbg, ubg=comp.ubg)
            stats = comp.solver.stats()
        except RuntimeError:  # an evaluation error inside IPOPT: this start failed
            continue
        finally:
            t_ipopt += time.perf_counter() - t_call
        total_iter += int(stats.get("iter_count", 0))
        w = np.asarray(out["x"]).reshape(u, 3, spline.n_waypoints).transpose(0, 2, 1)
        if not np.all(np.isfinite(w)):
            continue
        p, v, a = spline.sample(w, s0)
        dv = np.diff(v, axis=1) / dt
        feasible = np.abs(v).max() <= tol_v and np.abs(dv).max() <= tol_a
        if config.bound_spline_acceleration:
            feasible = feasible and np.abs(a[:, 1:]).max() <= tol_a
        if not feasible:
            continue
        rho = robustness(formula, p)
        cand = {
            "rho": float(rho),
            "best_start": start,
            "positions": p,
            "velocities": v,
            "accelerations": a,
            "waypoints": w,
            "rho_smooth": -float(out["f"]),
            "iterations": int(stats.get("iter_count", 0)),
            "solver_status": str(stats.get("return_status", "")),
        }
        if best is None or rho > best["rho"] + config.tie_tolerance_m:
            best = cand
        if config.stop_rho is not None and best["rho"] >= config.stop_rho:
            break
    timing = {
        "solve_time_s": time.perf_counter() - t0,
        "solve_cpu_s": time.process_time() - c0,
        "ipopt_time_s": t_ipopt,
        "build_time_s": 0.0 if hit else comp.build_time_s,
        "total_iterations": total_iter,
        "starts_run": runs,
    }
    if best is None:
        p, v, a = spline.sample(base, s0)
        return JointSolution(
            status=PlanStatus.SOLVER_FAILED,
            positions=p,
            velocities=v,
            accelerations=a,
            waypoints=base,
            rho=float(robustness(formula, p)),
            rho_smooth=float("nan"),
            iterations=0,
            best_start=-1,
            solver_status="no feasible start",
            **timing,
        )
    status = PlanStatus.SATISFIED if best["rho"] > 0.0 else PlanStatus.NOT_SATISFIED
    return JointSolution(status=status, **best, **timing)


def plan_uas(
    formula: Formula,
    position0,
    velocity0=(0.0, 0.0, 0.0),
    *,
    n_steps: int,
    dt: float,
    limits: KinematicLimits | None = None,
    config: PlannerConfig | None = None,
    seed: int = 0,
    key: int = 0,
) -> PlanResult:
    """Plan one UAS for its own mission (independent planning, Problem 1).

    Parameters
    ----------
    formula : Formula
        Reads agent 0 only.
    position0 : (3,) array
        Initial position [m].
    velocity0 : (3,) array
        Initial velocity [m/s].
    n_steps, dt, limits, config, seed
        As :func:`solve_fly_by_logic`.
    key : int
        This UAS's generator key (its index in the mission).
    """
    s0 = np.stack([np.asarray(position0, dtype=float), np.asarray(velocity0, dtype=float)])
    sol = solve_fly_by_logic(
        formula,
        s0[None],
        n_steps=n_steps,
        dt=dt,
        limits=limits,
        config=config,
        seed=seed,
        agent_keys=[key],
    )
    return PlanResult.from_joint(sol)
