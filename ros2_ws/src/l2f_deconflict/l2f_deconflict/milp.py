"""Centralised two-UAS MILP (eq. CentralMILP of the paper), solved with HiGHS.

Both UAS re-plan jointly; binaries ``b_{i,k}`` pick a face of the separation cube at each
step, with big-M rows ``H^i C (x'_1,k - x'_2,k) <= g^i + M_{k,i} (1 - b_{i,k})`` and
``sum_i b_{i,k} >= 1``.

Exact pruning, from the tube boxes alone (both boxes and delta are known before solving):
with both UAS in their tubes, ``z_k = p1_k - p2_k`` lies in the box
``[lo1_k - hi2_k, hi1_k - lo2_k]`` (a point at k = 0, where both states are fixed).
Over that box ``H^i z_k`` ranges in ``[h_min, h_max]``. Face ``i`` can hold at step ``k``
only if ``h_min <= g^i``, and holds for every trajectory in the tubes if ``h_max <= g^i``.
Hence, per step:

* some face always holds: no binary, no row (the step cannot be in conflict);
* no face can hold: the MILP is infeasible, reported without calling the solver;
* exactly one face can hold: its row is imposed directly, no binary;
* otherwise: one binary per possible face, with the tight ``M_{k,i} = h_max - g^i``
  (the smallest M for which ``b = 0`` leaves the row inactive over the box).

Objective ``L`` (:class:`MilpObjective`): the paper leaves L open. ``INPUT_L1`` (default)
is the L1 deviation of both UAS's inputs from the inputs of their plans,
``sum_{j,k} |u'_j,k - u_j,k|_1``: the smallest manoeuvre, which also makes the
decisions (the LSTM's labels) a deterministic function of the case rather than whatever
vertex the solver met first. ``FEASIBILITY`` (L = 0) suffices for Theorem 2 and is faster.
``INPUT_L1`` is modelled without rows of its own: each UAS's input is split around its
plan's, ``u = u_plan + w+ - w-`` with ``w+, w- >= 0`` bounded so that ``|u| <= u_max``, and
L = ``sum(w+ + w-)`` (exact, :func:`_split_bounds`); the usual ``t >= |u - u_plan|`` rows
double the row count and made each solve about 2x slower for the same optimum.

Decisions from a solution: at a step with binaries, among faces with ``b = 1`` the one
with the largest margin ``g^i - H^i z_k`` of the MILP's own re-simulated ``z_k``; at a step
without binaries, the face with the largest margin of that ``z_k`` (which is satisfied).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from enum import Enum

import highspy
import numpy as np
import scipy.sparse as sp

from l2f_core.geometry import SeparationFaces
from l2f_core.model import DoubleIntegrator
from l2f_deconflict.campc import dynamics_block, position_selector, state_bounds
from l2f_deconflict.case import ConflictCase

_INF = np.inf


class MilpObjective(Enum):
    """Objective L of the centralised MILP."""

    FEASIBILITY = "feasibility"
    INPUT_L1 = "input_l1"


class MilpStatus(Enum):
    """Outcome of the MILP.

    ``OPTIMAL``: solved to the configured gap. ``FEASIBLE``: the time limit hit with an
    incumbent. ``INFEASIBLE``: proved infeasible (by the pruning or by HiGHS).
    ``TIME_LIMIT``: the time limit hit without an incumbent. ``FAILED``: solver error.
    """

    OPTIMAL = "optimal"
    FEASIBLE = "feasible"
    INFEASIBLE = "infeasible"
    TIME_LIMIT = "time_limit"
    FAILED = "failed"

    @property
    def has_solution(self) -> bool:
        """Whether trajectories and decisions were returned."""
        return self in (MilpStatus.OPTIMAL, MilpStatus.FEASIBLE)


LEAN_SEARCH_OPTIONS: tuple[tuple[str, bool], ...] = (
    ("mip_heuristic_run_rins", False),
    ("mip_heuristic_run_rens", False),
    ("mip_allow_restart", False),
    ("mip_detect_symmetry", False),
    ("mip_heuristic_run_root_reduced_cost", False),
)
"""HiGHS options of ``MilpConfig.lean_search`` (benchmarks/bench_milp_label.py)."""


@dataclass(frozen=True)
class MilpConfig:
    """Settings of the centralised MILP.

    Attributes
    ----------
    objective : MilpObjective
        The objective L.
    time_limit : float
        HiGHS time limit [s].
    mip_rel_gap : float
        Relative optimality gap at which HiGHS stops.
    sep_margin, feas_margin : float
        Same tightening as the CA-MPC (:class:`~l2f_deconflict.campc.CampcConfig`), so
        that Theorem 2 compares like with like and the MILP's own trajectories pass the
        exact check [m, m/s].
    pruning : bool
        Exact pruning and tight big-M (default). Off: the paper's plain formulation with
        all ``6 (N+1)`` binaries and one constant ``big_m`` (kept as a cross-check).
    big_m : float
        The constant M used without pruning [m].
    lean_search : bool
        HiGHS branch-and-bound without the parts that cost more than they save on these
        small models (a few to a few tens of binaries): no RINS / RENS sub-MIPs, no
        restart after root fixing, no symmetry detection, no root reduced-cost
        heuristic (:data:`LEAN_SEARCH_OPTIONS`). It changes the search only, not the
        model or the gap: the optimum is the same (default on; off: HiGHS defaults).
    """

    objective: MilpObjective = MilpObjective.INPUT_L1
    time_limit: float = 30.0
    mip_rel_gap: float = 1e-4
    sep_margin: float = 1e-5
    feas_margin: float = 1e-6
    pruning: bool = True
    big_m: float = 100.0
    lean_search: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.objective, MilpObjective):
            object.__setattr__(self, "objective", MilpObjective(self.objective))
        for name in ("time_limit", "mip_rel_gap", "big_m"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0.0:
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        for name in ("sep_margin", "feas_margin"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0.0:
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")


@dataclass(frozen=True)
class MilpPruning:
    """What the tube boxes decide before solving.

    Attributes
    ----------
    possible : (N+1, m) bool
        Face ``i`` can hold at step ``k`` for some pair of trajectories in the tubes.
    guaranteed : (N+1,) bool
        Some face holds at step ``k`` for every pair in the tubes (no row needed).
    big_m : (N+1, m) array
        Tight big-M ``h_max - g`` per step and face [m] (meaningful where possible).
    """

    possible: np.ndarray
    guaranteed: np.ndarray
    big_m: np.ndarray

    @property
    def infeasible_steps(self) -> np.ndarray:
        """Steps where no face can hold: the MILP is infeasible."""
        return np.flatnonzero(~self.guaranteed & ~self.possible.any(axis=1))

    @property
    def binary_steps(self) -> np.ndarray:
        """Steps that need binaries (two or more possible faces, none guaranteed)."""
        return np.flatnonzero(~self.guaranteed & (self.possible.sum(axis=1) >= 2))

    @property
    def forced_steps(self) -> np.ndarray:
        """Steps with exactly one possible face, imposed without a binary."""
        return np.flatnonzero(~self.guaranteed & (self.possible.sum(axis=1) == 1))


@dataclass(frozen=True)
class MilpResult:
    """Solution of the centralised MILP.

    Attributes
    ----------
    status : MilpStatus
        See :class:`MilpStatus`.
    decisions : (N+1,) int array
        Face per step (see the module docstring); all -1 without a solution.
    states1, states2 : (N+1, 6) arrays
        Trajectories re-simulated from the initial states with the MILP's inputs.
    inputs1, inputs2 : (N, 3) arrays
        The MILP's accelerations, clipped to ``u_max`` [m/s^2].
    objective : float
        Value of L (``nan`` without a solution).
    mip_gap : float
        Final relative gap reported by HiGHS.
    n_binaries : int
        Binaries kept after pruning.
    n_forced_steps : int
        Steps whose single possible face was imposed directly.
    solve_time_s : float
        Wall clock of build + solve + re-simulation [s].
    """

    status: MilpStatus
    decisions: np.ndarray
    states1: np.ndarray
    states2: np.ndarray
    inputs1: np.ndarray
    inputs2: np.ndarray
    objective: float
    mip_gap: float
    n_binaries: int
    n_forced_steps: int
    solve_time_s: float

    @property
    def feasible(self) -> bool:
        """Whether a separating solution was found."""
        return self.status.has_solution


def prune(
    case: ConflictCase,
    model: DoubleIntegrator,
    faces: SeparationFaces | None = None,
    sep_margin: float = 1e-5,
    feas_margin: float = 1e-6,
) -> MilpPruning:
    """Exact binary pruning and tight big-M from the tube boxes (module docstring)."""
    faces = faces or SeparationFaces.cube(case.delta)
    lo1, hi1 = state_bounds(model, case.x1, case.rho1, feas_margin)
    lo2, hi2 = state_bounds(model, case.x2, case.rho2, feas_margin)
    n1 = case.n_steps + 1
    lo1, hi1 = lo1.reshape(n1, 6)[:, 0:3], hi1.reshape(n1, 6)[:, 0:3]
    lo2, hi2 = lo2.reshape(n1, 6)[:, 0:3], hi2.reshape(n1, 6)[:, 0:3]
    h_min, h_max = faces.box_extremes(lo1 - hi2, hi1 - lo2)
    g = faces.offsets - sep_margin
    possible = h_min <= g
    always = h_max <= g
    return MilpPruning(possible=possible, guaranteed=always.any(axis=1), big_m=h_max - g)


def _split_bounds(u_plan: np.ndarray, u_max: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Column bounds of ``[w+, w-]`` for ``u = u_plan + w+ - w-`` with ``|u| <= u_max``.

    With ``w = u - u_plan`` in ``[lo, hi] = [-u_max - u_plan, u_max - u_plan]``:
    ``w+`` in ``[max(lo, 0), max(hi, 0)]`` and ``w-`` in ``[max(-hi, 0), max(-lo, 0)]``.
    Every ``w`` of ``[lo, hi]`` is ``w+ - w-`` with ``w+ w- = 0`` inside these bounds, and
    every pair inside them gives ``w`` in ``[lo, hi]``; at an optimum of ``sum(w+ + w-)``
    one of the two is zero (else lowering both keeps ``w`` and the bounds and lowers the
    cost), so ``w+ + w- = |w|``: the same optimum as the row formulation ``t >= |w|``.
    """
    lo = -u_max - u_plan
    hi = u_max - u_plan
    zero = np.zeros_like(lo)
    return (
        np.concatenate([np.maximum(lo, zero), np.maximum(-hi, zero)]),
        np.concatenate([np.maximum(hi, zero), np.maximum(-lo, zero)]),
    )


def _empty_result(status, n, t0, n_bin=0, n_forced=0) -> MilpResult:
    nan6 = np.full((n + 1, 6), np.nan)
    nan3 = np.full((n, 3), np.nan)
    return MilpResult(
        status,
        np.full(n + 1, -1, dtype=np.int64),
        nan6,
        nan6,
        nan3,
        nan3,
        np.nan,
        np.nan,
        n_bin,
        n_forced,
        time.perf_counter() - t0,
    )


def solve_milp(
    case: ConflictCase,
    model: DoubleIntegrator,
    *,
    faces: SeparationFaces | None = None,
    config: MilpConfig | None = None,
) -> MilpResult:
    """Solve the centralised MILP for one conflict.

    Parameters
    ----------
    case : ConflictCase
        Planned trajectories, tubes and delta.
    model : DoubleIntegrator
        Dynamics and bounds (``model.dt`` must equal ``case.dt``).
    faces : SeparationFaces, optional
        Faces ``H, g``; default the cube of ``case.delta``.
    config : MilpConfig, optional
        Objective, time limit, tolerances.

    Returns
    -------
    MilpResult
    """
    t0 = time.perf_counter()
    cfg = config or MilpConfig()
    if not isinstance(case, ConflictCase):
        raise ValueError(f"case must be a ConflictCase, got {type(case).__name__}")
    if abs(case.dt - model.dt) > 1e-12:
        raise ValueError(f"case.dt {case.dt!r} differs from model.dt {model.dt!r}")
    faces = faces or SeparationFaces.cube(case.delta)
    n = case.n_steps
    m = faces.count
    pr = prune(case, model, faces, cfg.sep_margin, cfg.feas_margin)
    if not cfg.pruning:
        pr = MilpPruning(
            possible=np.ones((n + 1, m), dtype=bool),
            guaranteed=np.zeros(n + 1, dtype=bool),
            big_m=np.full((n + 1, m), float(cfg.big_m)),
        )
    if pr.infeasible_steps.size:
        return _empty_result(MilpStatus.INFEASIBLE, n, t0)
    bin_steps = pr.binary_steps
    forced = pr.forced_steps
    nx, nu = 6 * (n + 1), 3 * n
    l1 = cfg.objective is MilpObjective.INPUT_L1
    # Columns per UAS: [x (nx), u (nu)] for FEASIBILITY; for INPUT_L1 the input is split
    # around the plan's, u = u_plan + w+ - w- with w+, w- >= 0 and cost sum(w+ + w-):
    # the L1 deviation with no extra row (see _split_bounds for the exactness argument).
    nuc = 2 * nu if l1 else nu
    wid = nx + nuc
    # Binaries: (step, face) pairs kept.
    bk, bi = np.nonzero(pr.possible[bin_steps])
    bk = bin_steps[bk]
    nb = bk.size
    ncol = 2 * wid + nb
    c_b0 = 2 * wid

    dyn = dynamics_block(model, n)  # [ax, bu] over [x, u]
    u_plan1 = model.plan_inputs(case.x1).ravel()
    u_plan2 = model.plan_inputs(case.x2).ravel()
    if l1:
        bu = dyn[:, nx:]
        dyn = sp.hstack([dyn, -bu], format="csr")  # [ax, bu, -bu] over [x, w+, w-]
        dyn_rhs = [-(bu @ u_plan1), -(bu @ u_plan2)]
    else:
        dyn_rhs = [np.zeros(6 * n), np.zeros(6 * n)]
    blocks = [sp.hstack([sp.block_diag([dyn, dyn], format="csr"),
                         sp.csr_matrix((12 * n, nb))], format="csr")]  # fmt: skip
    rhs = np.concatenate(dyn_rhs)
    row_lo = [rhs]
    row_hi = [rhs.copy()]
    g = faces.offsets - cfg.sep_margin
    sel = position_selector(n, faces.normals)  # rows (k, i) -> H^i p_k

    def sep_rows(k_idx, i_idx):
        r = sel[k_idx * m + i_idx]  # (R, nx)
        zu = sp.csr_matrix((r.shape[0], nuc))
        return sp.hstack([r, zu, -r, zu], format="csr")

    # Forced steps: one hard row each.
    if forced.size:
        fi = np.argmax(pr.possible[forced], axis=1)
        rows = sep_rows(forced, fi)
        blocks.append(sp.hstack([rows, sp.csr_matrix((forced.size, nb))], format="csr"))
        row_lo.append(np.full(forced.size, -_INF))
        row_hi.append(g[fi])
    if nb:
        # Big-M rows: H^i (p1 - p2) + M b <= g + M.
        big_m = pr.big_m[bk, bi]
        rows = sep_rows(bk, bi)
        bcols = sp.csr_matrix((big_m, (np.arange(nb), np.arange(nb))), shape=(nb, nb))
        blocks.append(sp.hstack([rows, bcols], format="csr"))
        row_lo.append(np.full(nb, -_INF))
        row_hi.append(g[bi] + big_m)
        # sum_i b_{i,k} >= 1 at each binary step.
        step_of = np.searchsorted(bin_steps, bk)
        srow = sp.csr_matrix((np.ones(nb), (step_of, np.arange(nb))), shape=(bin_steps.size, nb))
        blocks.append(sp.hstack([sp.csr_matrix((bin_steps.size, 2 * wid)), srow], format="csr"))
        row_lo.append(np.ones(bin_steps.size))
        row_hi.append(np.full(bin_steps.size, _INF))
    cost = np.zeros(ncol)
    if l1:
        cost[nx:wid] = 1.0
        cost[wid + nx : 2 * wid] = 1.0
    a = sp.vstack(blocks, format="csc")
    a.sort_indices()
    lo1, hi1 = state_bounds(model, case.x1, case.rho1, cfg.feas_margin)
    lo2, hi2 = state_bounds(model, case.x2, case.rho2, cfg.feas_margin)
    if l1:
        ulo1, uhi1 = _split_bounds(u_plan1, np.tile(model.u_max, n))
        ulo2, uhi2 = _split_bounds(u_plan2, np.tile(model.u_max, n))
    else:
        ulo1 = ulo2 = np.tile(-model.u_max, n)
        uhi1 = uhi2 = np.tile(model.u_max, n)
    col_lo = np.concatenate([lo1, ulo1, lo2, ulo2, np.zeros(nb)])
    col_hi = np.concatenate([hi1, uhi1, hi2, uhi2, np.ones(nb)])

    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("time_limit", float(cfg.time_limit))
    h.setOptionValue("mip_rel_gap", float(cfg.mip_rel_gap))
    if cfg.lean_search:
        for key, value in LEAN_SEARCH_OPTIONS:
            h.setOptionValue(key, value)
    # No "threads" option: HiGHS fixes its global scheduler at the first solve of the
    # process, and a later different value makes run() fail.
    lp = highspy.HighsLp()
    lp.num_col_ = ncol
    lp.num_row_ = a.shape[0]
    lp.col_cost_ = cost
    lp.col_lower_ = col_lo
    lp.col_upper_ = col_hi
    lp.row_lower_ = np.concatenate(row_lo)
    lp.row_upper_ = np.concatenate(row_hi)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = a.indptr.astype(np.int32)
    lp.a_matrix_.index_ = a.indices.astype(np.int32)
    lp.a_matrix_.value_ = a.data.astype(float)
    integrality = [highspy.HighsVarType.kContinuous] * (ncol - nb)
    integrality += [highspy.HighsVarType.kInteger] * nb
    lp.integrality_ = integrality
    h.passModel(lp)
    h.run()
    ms = h.getModelStatus()
    info = h.getInfo()
    has_sol = int(info.primal_solution_status) == 2  # kSolutionStatusFeasible
    if ms == highspy.HighsModelStatus.kOptimal:
        status = MilpStatus.OPTIMAL
    elif ms == highspy.HighsModelStatus.kInfeasible:
        return _empty_result(MilpStatus.INFEASIBLE, n, t0, nb, forced.size)
    elif ms == highspy.HighsModelStatus.kTimeLimit:
        status = MilpStatus.FEASIBLE if has_sol else MilpStatus.TIME_LIMIT
    else:
        status = MilpStatus.FEASIBLE if has_sol else MilpStatus.FAILED
    if not status.has_solution:
        return _empty_result(status, n, t0, nb, forced.size)
    x = np.array(h.getSolution().col_value)
    if l1:
        u1 = u_plan1 + x[nx : nx + nu] - x[nx + nu : wid]
        u2 = u_plan2 + x[wid + nx : wid + nx + nu] - x[wid + nx + nu : 2 * wid]
    else:
        u1, u2 = x[nx:wid], x[wid + nx : 2 * wid]
    u1 = np.clip(u1.reshape(n, 3), -model.u_max, model.u_max)
    u2 = np.clip(u2.reshape(n, 3), -model.u_max, model.u_max)
    s1 = model.simulate(case.x1[0], u1)
    s2 = model.simulate(case.x2[0], u2)
    margins = faces.margins(s1[:, 0:3] - s2[:, 0:3])  # (N+1, m)
    decisions = np.argmax(margins, axis=1).astype(np.int64)
    if nb:
        on = x[c_b0:] > 0.5
        masked = np.full((n + 1, m), -_INF)
        masked[bk[on], bi[on]] = margins[bk[on], bi[on]]
        decisions[bin_steps] = np.argmax(masked[bin_steps], axis=1)
    gap = float(info.mip_gap) if np.isfinite(info.mip_gap) else np.nan
    obj = float(info.objective_function_value)
    return MilpResult(
        status,
        decisions,
        s1,
        s2,
        u1,
        u2,
        obj,
        gap,
        nb,
        int(forced.size),
        time.perf_counter() - t0,
    )
