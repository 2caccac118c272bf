"""Collision-avoidance MPC (eq. campc of the paper) as a persistent linear program.

One UAS ``j`` with planned states ``x_j`` re-plans its inputs to stay in its robustness
tube while keeping, at every step ``k``, the face ``d_k`` chosen by conflict resolution
between itself and a trajectory ``x_avoid`` it must avoid::

    min  sum_k lambda_k
    s.t. x'_0 = x_j,0,  x'_{k+1} = A x'_k + B u'_k             k = 0..N-1
         |C x'_k - C x_j,k|_inf <= rho                           k = 0..N
         prty * H^{d_k} C (x_avoid,k - x'_k) <= g^{d_k} + lambda_k,  lambda_k >= 0
         |u'_k| <= u_max, |v'_k| <= v_max                        (per axis)

Formulation (measured): states are kept as variables (sparse, banded dynamics rows)
rather than condensed into affine functions of u. On 180 generated conflicts with greedy
decisions, HiGHS warm solves took 1.22 ms p50 sparse vs 1.84 ms condensed (the
condensed rows are dense: 10 K non-zeros for 161 columns), and OSQP converged no better
condensed (8 of 12 hard LPs still at the iteration limit).

Each step owns one separation row per face, with fixed coefficients ``-prty H^i``;
choosing ``d_k`` only switches which row of step ``k`` gets a finite upper bound. The
sparsity pattern and every matrix value are therefore built once per
``(N, model, faces, prty)``; a solve updates bounds only (OSQP ``update(l=, u=)`` with
warm start, P = 0; HiGHS ``changeColsBounds`` / ``changeRowsBounds`` on a persistent
model, presolve off, whose last basis is the warm start).

Backends. HiGHS (dual simplex) is the default: exact vertices, 1.2 ms p50 warm. OSQP
(ADMM, polish on) converges in ~100 iterations where the decisions are good, but on LPs
whose decisions demand large slacks (random decisions, flips of greedy's) it often
reaches its iteration limit, at any eps, rho, sigma, scaling or with a small proximal
term (tried); its polish step fails on these degenerate LPs. Where OSQP returns no
solution, or one that fails the re-simulation check, the solve falls back to HiGHS
(``CampcConfig.osqp_fallback``) and the result's ``backend`` says so.

Exactness. The separation rows are tightened by ``sep_margin`` (10 um) and the tube and
velocity bounds by ``feas_margin`` (1 um), so that a zero-slack LP solution still meets
``>= delta`` and the tube after round-off (ADMM residuals integrate over the horizon).
The solver's inputs are clipped to ``u_max`` and re-simulated through
:meth:`DoubleIntegrator.simulate`; the reported slacks ``lambdas`` are recomputed
exactly from that re-simulated trajectory against the true ``g`` (no margin), so "zero
slack" is a statement about the trajectory the UAS would fly, not about a solver iterate.

Input objective (an improvement beside the paper, off by default). The paper's LP has
no cost on the inputs, so the simplex returns a vertex whose accelerations jump between
``+-u_max`` from one step to the next (measured: a largest step of 11.8 m/s^2 on every
case), which a real attitude controller cannot follow. With ``CampcConfig.input_weight``
``w_u`` (and optionally ``input_rate_weight`` ``w_du``) the solver returns, among the
solutions of least slack, one minimising ``w_u sum_k |u_k - u_plan,k|_1 + w_du sum_k
|u_{k+1} - u_k|_1``, with ``u_plan = model.plan_inputs(x_plan)``; still LPs, on a second
persistent model. The slack optimum is kept exactly (within ``lex_tol``), not by trusting
the weights to be small: a weighted solve is accepted only when its exact slack is zero
or its LP slack matches the faithful LP's optimum, else the lexicographic pair (faithful
LP, then the input terms under ``sum lambda <= optimum + lex_tol / 2``) is solved. (The
exact slack of LP-optimal points is not unique, for the faithful LP too: it can differ by
up to the row tightening, ``sep_margin`` plus the segment margin, per step with slack; a
smooth point keeps the faithful one's zero slack against ``x_avoid``.) See
:class:`SmoothMethod` and
``benchmarks/bench_campc_smooth.py``: on 300 generated conflicts with greedy decisions,
weighted-then-verified needed 1.16 LP solves per call, 1.6-2.0 ms p50 against 1.5-1.6
ms for the faithful LP (two runs on a loaded machine); always lexicographic ~6 ms; the
rate term ~7 ms (10x the simplex iterations). The OSQP backend works but is not
reasonable here: ADMM reaches its iteration limit on most of these LPs and the HiGHS
fallback answers (~130 ms p50).

The joint LP (:class:`JointLpSolver`, an improvement beside the paper) is the MILP with
its binaries fixed to ``d``: both UAS move at once, ``H^{d_k} C (x'_1,k - x'_2,k) <= g +
lambda_k``. Given decisions for which the MILP is feasible, it has a zero-slack solution
by construction.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from enum import Enum

import highspy
import numpy as np
import osqp
import scipy.sparse as sp

from l2f_core.geometry import SeparationFaces, segment_excursion
from l2f_core.model import DoubleIntegrator

_INF = np.inf

SMOOTH_INPUT_WEIGHT = 1e-4
"""``w_u`` of :meth:`CampcConfig.smooth`. Small enough that the weighted LP alone kept the
slack optimum on all 300 sampled LPs (150 greedy, 150 perturbed decisions); at 1e-3 it
gave up slack on 23 and at 1e-2 on 134, which the verification then repairs at the cost
of a third LP. Large against HiGHS's dual tolerance (1e-7), so the input terms are still
minimised (cross-checked in ``test_l2f_campc_smooth.py``)."""
OTHERS_WEIGHT = 1.0
"""Default :attr:`CampcConfig.others_weight`: a metre short of separation from a third UAS
costs as much as one from the conflict's peer."""
SMOOTH_RATE_WEIGHT = 0.0
"""``w_du`` of :meth:`CampcConfig.smooth`: off, the rate rows cost ~10x simplex iterations."""
SMOOTH_RATE_PRESET_WEIGHT = 1e-4
"""``w_du`` of the ``greedy-smooth-rate`` pipeline."""


class LpBackend(Enum):
    """LP solver behind the CA-MPC."""

    OSQP = "osqp"
    HIGHS = "highs"


class SmoothMethod(Enum):
    """How a CA-MPC with an input objective keeps the paper's slack optimum exactly.

    ``WEIGHTED``: solve ``min sum lambda + w_u sum|u - u_plan| + w_du sum|du|`` first;
    accept it when its exact slack is zero (no trajectory has less, so it is also the
    lexicographic optimum), else fall through to the lexicographic solve.
    ``LEXICOGRAPHIC``: always solve the faithful LP first, then minimise the input terms
    subject to ``sum lambda <= optimum + lex_tol / 2``.
    """

    WEIGHTED = "weighted"
    LEXICOGRAPHIC = "lexicographic"


class CampcStatus(Enum):
    """Outcome of one CA-MPC (or joint LP) solve.

    ``OPTIMAL``: the solver reports optimality and the re-simulated trajectory meets the
    tube, input and velocity bounds within ``feas_tol``. ``INACCURATE``: a solution came
    back but the solver flagged it inaccurate or the re-simulated trajectory breaks a
    bound by more than ``feas_tol``; its inputs are still returned. ``INFEASIBLE``: the
    tube / velocity constraints admit no trajectory (the slacks can always absorb
    separation). ``FAILED``: no usable solution (iteration limit, solver error).
    """

    OPTIMAL = "optimal"
    INACCURATE = "inaccurate"
    INFEASIBLE = "infeasible"
    FAILED = "failed"

    @property
    def has_solution(self) -> bool:
        """Whether inputs and a trajectory were returned."""
        return self in (CampcStatus.OPTIMAL, CampcStatus.INACCURATE)


@dataclass(frozen=True)
class CampcConfig:
    """Settings of the CA-MPC LP.

    Attributes
    ----------
    backend : LpBackend
        HiGHS (default: dual simplex on a persistent model, exact vertices, measured
        faster) or OSQP (ADMM; converges quickly where the decisions are good, but often
        reaches its iteration limit where they demand large slacks, see
        ``benchmarks/bench_campc.py``; ``osqp_fallback`` then re-solves with HiGHS).
    sep_margin : float
        Tightening [m] of the separation rows, so that zero slack survives round-off
        (ADMM residuals integrate over the horizon: 10 um covers OSQP at 1e-7).
    feas_margin : float
        Tightening [m, m/s] of the tube and velocity bounds for the same reason.
    slack_tol : float
        A CA-MPC has "zero slack" (Algorithm 1's test ``sum_k lambda_k = 0``) when the
        exact slack sum of the re-simulated trajectory is ``<= slack_tol`` [m].
    feas_tol : float
        Tolerance [m, m/s] on the re-simulated tube and velocity bounds.
    osqp_eps_abs, osqp_eps_rel : float
        OSQP termination tolerances (the polish step then recovers a vertex).
    osqp_max_iter : int
        OSQP iteration limit.
    osqp_gap_tol : float
        Optimality check of an OSQP answer: a "solved" status with a duality gap above
        this [m] is treated as inaccurate (and falls back to HiGHS).
    osqp_polish : bool
        OSQP solution polishing (on; on these degenerate LPs it rarely succeeds, the
        returned point is then the ADMM iterate, checked by re-simulation).
    osqp_fallback : bool
        Re-solve with HiGHS when OSQP returns no solution (ADMM converges slowly on LPs
        whose decisions demand large slacks, e.g. random decisions; measured in
        ``benchmarks/bench_campc.py``). The result's ``backend`` says who solved it.
    highs_time_limit : float
        HiGHS time limit per LP [s].
    input_weight : float
        ``w_u`` [m of slack per m/s^2 of input, i.e. s^2] of the secondary objective
        ``w_u sum_k |u_k - u_plan,k|_1`` (an improvement beside the paper; 0, the
        default, is the paper's pure-slack LP, solved exactly as before).
    input_rate_weight : float
        ``w_du`` of ``w_du sum_k |u_{k+1} - u_k|_1`` (0 by default).
    smooth_method : SmoothMethod
        How the slack optimum is kept with an input objective (see
        :class:`SmoothMethod`; measured in ``benchmarks/bench_campc_smooth.py``).
    segment_separation : bool
        Keep the separation between samples too (an improvement beside the paper, off
        by default): at step ``k >= 1`` the face ``d_{k-1}`` must hold as well as
        ``d_k``, and every separation row is tightened by
        :func:`~l2f_core.geometry.segment_excursion`, so both ends of each ZOH
        segment lie on its face with room for the parabola between them. The paper's
        sampled constraints let two UAS swap sides of an axis within one step (faces
        X_NEG then X_POS: through each other); here that costs slack. Decisions with
        such switches are repaired by :func:`~l2f_core.geometry.bridge_opposite_faces`.
    others_weight : float
        Objective weight of each slack ``mu`` against a further trajectory
        (``CampcSolver(n_others=...)``, an improvement beside the paper) relative to the
        conflict peer's slack ``lambda`` (1) [-]; default :data:`OTHERS_WEIGHT`.
    terminal_margin : float
        At the last step N the position must lie ``terminal_margin`` inside the tube and
        the velocity within ``terminal_margin`` per second of ``x_plan[N, 3:6]`` (the
        plan's) [m] (an improvement beside the paper, 0: off), whenever that leaves no more
        slack than the LP without it: a preference, never a cost in separation (see
        :meth:`CampcSolver._solve_smooth`; without an input objective, the LP is solved
        with the margin and, if that leaves slack, again without it). After
        a revision its UAS returns to the plan through a blend of up to 1 s inside the
        tube; without this a revision tends to end at the tube's edge moving outwards,
        and the blend that fits in the tube is then short and steep (measured in the
        4-UAS case study: 24 of 26 blends 0.3 s long, asking about 16 m/s^2).
    lex_tol : float
        Slack tolerance [m] of the lexicographic phase: it solves with ``sum lambda <=
        optimum + lex_tol / 2`` and its answer is kept only if its LP slack is within
        ``lex_tol`` of the faithful LP's (1e-7: HiGHS's primal feasibility tolerance;
        ``max(lex_tol, osqp_gap_tol)`` where OSQP solved the faithful LP).
    """

    backend: LpBackend = LpBackend.HIGHS
    sep_margin: float = 1e-5
    feas_margin: float = 1e-6
    slack_tol: float = 1e-9
    feas_tol: float = 1e-6
    osqp_eps_abs: float = 1e-7
    osqp_eps_rel: float = 1e-7
    osqp_max_iter: int = 4000
    osqp_gap_tol: float = 1e-5
    osqp_polish: bool = True
    osqp_fallback: bool = True
    highs_time_limit: float = 1.0
    input_weight: float = 0.0
    input_rate_weight: float = 0.0
    smooth_method: SmoothMethod = SmoothMethod.WEIGHTED
    lex_tol: float = 1e-7
    segment_separation: bool = False
    terminal_margin: float = 0.0
    others_weight: float = OTHERS_WEIGHT

    def __post_init__(self) -> None:
        if not isinstance(self.backend, LpBackend):
            object.__setattr__(self, "backend", LpBackend(self.backend))
        if not isinstance(self.smooth_method, SmoothMethod):
            try:
                object.__setattr__(self, "smooth_method", SmoothMethod(self.smooth_method))
            except ValueError:
                raise ValueError(
                    f"smooth_method must be 'weighted' or 'lexicographic', "
                    f"got {self.smooth_method!r}"
                ) from None
        for name in (
            "sep_margin",
            "feas_margin",
            "slack_tol",
            "feas_tol",
            "input_weight",
            "input_rate_weight",
            "terminal_margin",
        ):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0.0:
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        for name in (
            "osqp_eps_abs",
            "osqp_eps_rel",
            "osqp_gap_tol",
            "highs_time_limit",
            "lex_tol",
            "others_weight",
        ):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0.0:
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        if int(self.osqp_max_iter) < 1:
            raise ValueError(f"osqp_max_iter must be >= 1, got {self.osqp_max_iter!r}")

    @property
    def has_input_objective(self) -> bool:
        """Whether the LP carries the secondary input objective (a weight > 0)."""
        return self.input_weight > 0.0 or self.input_rate_weight > 0.0

    @classmethod
    def smooth(cls, **overrides) -> CampcConfig:
        """The ``smooth`` preset: :data:`SMOOTH_INPUT_WEIGHT`, :data:`SMOOTH_RATE_WEIGHT`.

        ``overrides`` are any other fields (``backend=...``) or the weights themselves.
        """
        kw = {"input_weight": SMOOTH_INPUT_WEIGHT, "input_rate_weight": SMOOTH_RATE_WEIGHT}
        kw.update(overrides)
        return cls(**kw)


@dataclass(frozen=True)
class CampcResult:
    """Solution of one CA-MPC.

    Attributes
    ----------
    status : CampcStatus
        See :class:`CampcStatus`.
    slack : float
        Exact slack sum ``sum_k lambda_k`` of the re-simulated trajectory [m]
        (``inf`` without a solution).
    lambdas : (N+1,) array
        Exact per-step slacks ``max(0, prty H^{d_k}(p_avoid,k - p'_k) - g^{d_k})`` [m].
    lp_objective : float
        The solver's own objective value (tightened rows) [m]; with an input objective,
        the slack part ``sum_k lambda_k`` of the LP solution only.
    states : (N+1, 6) array
        Trajectory re-simulated from ``x_plan[0]`` with ``inputs`` [m, m/s].
    inputs : (N, 3) array
        Accelerations, clipped to ``u_max`` [m/s^2].
    tube_violation : float
        Largest excess of the re-simulated positions over the tube [m].
    velocity_violation : float
        Largest excess of the re-simulated velocities over ``v_max`` [m/s].
    iterations : int
        Solver iterations (ADMM or simplex).
    solve_time_s : float
        Wall clock of the call: bound updates, solve and re-simulation [s].
    slack_tol : float
        Tolerance of :attr:`zero_slack` [m].
    backend : LpBackend or None
        The solver that produced the solution (HiGHS after an OSQP fallback).
    lp_solves : int
        LPs solved in the call (1 for the faithful LP; 1 to 3 with an input objective).
    smoothed : bool
        The inputs minimise the configured input objective among the slack-optimal
        solutions (False for the faithful LP, and where the smooth solve fell back to the
        faithful solution).
    input_deviation : float
        ``sum_k |u_k - u_plan,k|_1`` of ``inputs`` [m/s^2] (nan without a solution).
    input_variation : float
        Total variation ``sum_k |u_{k+1} - u_k|_1`` of ``inputs`` [m/s^2].
    others_slack : float
        Exact slack sum against the ``others`` trajectories of the solve [m] (0: none).
    """

    status: CampcStatus
    slack: float
    lambdas: np.ndarray
    lp_objective: float
    states: np.ndarray
    inputs: np.ndarray
    tube_violation: float
    velocity_violation: float
    iterations: int
    solve_time_s: float
    slack_tol: float = 1e-9
    backend: LpBackend | None = None
    lp_solves: int = 1
    smoothed: bool = False
    input_deviation: float = float("nan")
    input_variation: float = float("nan")
    others_slack: float = 0.0

    @property
    def zero_slack(self) -> bool:
        """Algorithm 1's ``sum_k lambda_k = 0``, on exact slacks within ``slack_tol``."""
        return self.status.has_solution and self.slack <= self.slack_tol


# --------------------------------------------------------------------------- helpers


def _check_states(value, name: str, n_steps: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n_steps + 1, 6):
        raise ValueError(f"{name} must have shape ({n_steps + 1}, 6), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0].tolist()
        raise ValueError(f"{name} holds a non-finite value at index {bad}")
    return arr


def _check_radius(rho, name: str = "rho") -> float:
    try:
        r = float(rho)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number >= 0, got {rho!r}") from None
    if not np.isfinite(r) or r < 0.0:
        raise ValueError(f"{name} must be finite and >= 0, got {rho!r}")
    return r


def check_decisions(decisions, n_steps: int, n_faces: int = 6) -> np.ndarray:
    """Validate a decision sequence: (N+1,) integers in ``0..n_faces-1``.

    Raises
    ------
    ValueError
        Naming ``decisions`` and what is wrong with it.
    """
    arr = np.asarray(decisions)
    if arr.shape != (n_steps + 1,):
        raise ValueError(f"decisions must have shape ({n_steps + 1},), got {arr.shape}")
    if arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
            raise ValueError(f"decisions must be integers, got {arr!r}")
    elif arr.dtype.kind not in "iu":
        raise ValueError(f"decisions must be integers, got dtype {arr.dtype}")
    d = arr.astype(np.int64)
    if np.any(d < 0) or np.any(d >= n_faces):
        bad = int(d[(d < 0) | (d >= n_faces)][0])
        raise ValueError(f"decisions must lie in 0..{n_faces - 1}, got {bad}")
    return d


def _check_prty(prty) -> int:
    if prty not in (-1, 1):
        raise ValueError(f"prty must be -1 or +1, got {prty!r}")
    return int(prty)


def dynamics_block(model: DoubleIntegrator, n_steps: int) -> sp.csc_matrix:
    """(6N, 6(N+1) + 3N) rows ``x_{k+1} - A x_k - B u_k = 0`` over ``[X, U]`` columns."""
    a, b = model.A, model.B
    n = n_steps
    e = sp.eye(n + 1, k=1, format="csr")[:n]  # picks x_{k+1}
    s = sp.eye(n + 1, format="csr")[:n]  # picks x_k
    ax = sp.kron(e, sp.eye(6)) - sp.kron(s, sp.csr_matrix(a))
    bu = -sp.kron(sp.eye(n), sp.csr_matrix(b))
    return sp.hstack([ax, bu], format="csc")


def position_selector(n_steps: int, normals: np.ndarray) -> sp.csr_matrix:
    """((N+1) m, 6(N+1)) rows ``H^i C x_k`` ordered step-major, face-minor."""
    m = normals.shape[0]
    hc = np.hstack([normals, np.zeros((m, 3))])
    return sp.kron(sp.eye(n_steps + 1), sp.csr_matrix(hc), format="csr")


def state_bounds(
    model: DoubleIntegrator, x_plan: np.ndarray, rho: float, margin: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the state columns: ``x_0`` fixed, tube on positions, ``v_max`` after k=0.

    ``margin`` [m, m/s] shrinks the tube and the velocity box (never below zero width).

    Returns
    -------
    (lo, hi) : (6(N+1),) arrays, step-major.
    """
    n1 = x_plan.shape[0]
    r = max(rho - margin, 0.0)
    vm = np.maximum(model.v_max - margin, 0.0)
    lo = np.empty((n1, 6))
    hi = np.empty((n1, 6))
    lo[:, 0:3] = x_plan[:, 0:3] - r
    hi[:, 0:3] = x_plan[:, 0:3] + r
    lo[:, 3:6] = -vm
    hi[:, 3:6] = vm
    lo[0] = x_plan[0]
    hi[0] = x_plan[0]
    return lo.ravel(), hi.ravel()


def _cube_offsets(delta) -> np.ndarray:
    """(6,) cube offsets ``-delta`` without building a SeparationFaces per solve."""
    d = float(delta)
    if not np.isfinite(d) or d <= 0.0:
        raise ValueError(f"delta must be finite and > 0, got {delta!r}")
    return np.full(6, -d)


def _slack_optimal(res: CampcResult, faithful: CampcResult, tol: float) -> bool:
    """Whether ``res`` is as slack-optimal as the faithful LP's ``faithful`` answer.

    Its LP slack (the objective the LP proves optimal) within ``tol``, and zero exact
    slack against ``x_avoid`` wherever the faithful answer has it. The exact slacks of
    LP-optimal points are not unique: the rows are tightened by ``sep_margin`` and the
    segment margin (15 mm at 5.9 m/s^2 and 0.1 s), and the exact slack can differ by up to
    that per step with slack. Asking also for the vertex's exact total refused smooth
    points over a few mm and flew the vertex's bang-bang inputs, which the vehicle
    tracked 0.25-0.38 m off in the 4-UAS case study.
    """
    return res.lp_objective <= faithful.lp_objective + tol and (
        res.zero_slack or not faithful.zero_slack
    )


def _total_slack(res: CampcResult) -> float:
    """Exact slack against ``x_avoid`` and the others together, what the LP minimises.

    The smooth LP may move slack between them without changing the sum, which is allowed.
    """
    return res.slack + res.others_slack


def _clip_and_simulate(
    model: DoubleIntegrator, x0: np.ndarray, u: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    u = np.clip(u, -model.u_max, model.u_max)
    return u, model.simulate(x0, u)


# ---------------------------------------------------------------------------- backends


class _LpSolver:
    """Persistent LP ``min c'x  s.t.  row_lo <= A x <= row_hi, col_lo <= x <= col_hi``.

    ``A`` and ``c`` are fixed; each :meth:`solve` changes bounds only, and HiGHS is told
    about those of ``changing_cols`` / ``changing_rows`` (the others' bounds never change)
    that differ from the last solve's: HiGHS's cost is per index passed, and most
    separation rows stay unbounded from one solve to the next. The HiGHS model is built
    on first use (as the backend, or as the fallback of OSQP).
    """

    def __init__(
        self,
        a: sp.csc_matrix,
        c: np.ndarray,
        config: CampcConfig,
        changing_cols: np.ndarray | None = None,
        changing_rows: np.ndarray | None = None,
    ) -> None:
        self.n = a.shape[1]
        self.m = a.shape[0]
        self.backend = config.backend
        self._config = config
        self._a = a.tocsc()
        self._a.sort_indices()
        self._c = np.asarray(c, dtype=float)
        self._h = None
        self._held = None  # the bounds of the changing columns / rows HiGHS holds
        self._osqp = None
        cols = np.arange(self.n) if changing_cols is None else changing_cols
        rows = np.arange(self.m) if changing_rows is None else changing_rows
        self._cols = np.asarray(cols, dtype=np.int32)
        self._rows = np.asarray(rows, dtype=np.int32)
        if self.backend is LpBackend.OSQP:
            # Variable bounds become identity rows below A; P = 0 (a pure LP).
            self._a_osqp = sp.vstack([self._a, sp.eye(self.n, format="csc")], format="csc")
            self._p = sp.csc_matrix((self.n, self.n))

    def _setup_highs(self, col_lo, col_hi, row_lo, row_hi) -> None:
        cfg = self._config
        h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("presolve", "off")  # presolve would discard the warm basis
        h.setOptionValue("solver", "simplex")
        h.setOptionValue("time_limit", float(cfg.highs_time_limit))
        # The simplex is serial either way; with threads 0 every run() counts the cores
        # and sets up the task scheduler: 0.35-0.7 ms of a 2 ms solve (see _solve_highs).
        h.setOptionValue("threads", 1)
        lp = highspy.HighsLp()
        lp.num_col_ = self.n
        lp.num_row_ = self.m
        lp.col_cost_ = self._c
        lp.col_lower_ = col_lo
        lp.col_upper_ = col_hi
        lp.row_lower_ = row_lo
        lp.row_upper_ = row_hi
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_ = self._a.indptr.astype(np.int32)
        lp.a_matrix_.index_ = self._a.indices.astype(np.int32)
        lp.a_matrix_.value_ = self._a.data.astype(float)
        h.passModel(lp)
        self._h = h
        self._held = self._changing(col_lo, col_hi, row_lo, row_hi)

    def _changing(self, col_lo, col_hi, row_lo, row_hi) -> tuple[np.ndarray, ...]:
        """The bounds of the changing columns and rows (copies)."""
        c, r = self._cols, self._rows
        return col_lo[c], col_hi[c], row_lo[r], row_hi[r]

    def _setup_osqp(self, lo, hi) -> None:
        cfg = self._config
        self._osqp = osqp.OSQP()
        self._osqp.setup(
            self._p,
            self._c,
            self._a_osqp,
            lo,
            hi,
            verbose=False,
            eps_abs=cfg.osqp_eps_abs,
            eps_rel=cfg.osqp_eps_rel,
            eps_prim_inf=1e-6,
            eps_dual_inf=1e-6,
            max_iter=int(cfg.osqp_max_iter),
            polishing=cfg.osqp_polish,
            polish_refine_iter=5,
            warm_starting=True,
        )

    def solve(self, col_lo, col_hi, row_lo, row_hi):
        """Solve with new bounds.

        Returns
        -------
        (status, x or empty, objective, iterations, backend that answered)
        """
        if self.backend is LpBackend.HIGHS:
            return (*self._solve_highs(col_lo, col_hi, row_lo, row_hi), LpBackend.HIGHS)
        out = self._solve_osqp(col_lo, col_hi, row_lo, row_hi)
        if out[0] is CampcStatus.OPTIMAL or not self._config.osqp_fallback:
            return (*out, LpBackend.OSQP)
        st, x, obj, it = self._solve_highs(col_lo, col_hi, row_lo, row_hi)
        return st, x, obj, it + out[3], LpBackend.HIGHS

    def solve_highs(self, col_lo, col_hi, row_lo, row_hi):
        """Solve with HiGHS whatever the configured backend (status, x, objective, iters)."""
        return self._solve_highs(col_lo, col_hi, row_lo, row_hi)

    def _solve_highs(self, col_lo, col_hi, row_lo, row_hi):
        if self._h is None:
            self._setup_highs(col_lo, col_hi, row_lo, row_hi)
        else:
            held = self._changing(col_lo, col_hi, row_lo, row_hi)
            c = self._cols[(held[0] != self._held[0]) | (held[1] != self._held[1])]
            r = self._rows[(held[2] != self._held[2]) | (held[3] != self._held[3])]
            if c.size:
                self._h.changeColsBounds(c.size, c, col_lo[c], col_hi[c])
            if r.size:
                self._h.changeRowsBounds(r.size, r, row_lo[r], row_hi[r])
            self._held = held
        h = self._h
        # HiGHS's time limit counts the instance's cumulative run time: re-arm it per solve.
        h.setOptionValue("time_limit", h.getRunTime() + self._config.highs_time_limit)
        if h.run() == highspy.HighsStatus.kError and (
            h.getModelStatus() == highspy.HighsModelStatus.kNotset
        ):
            # Refused before solving: another HiGHS of this process (a MILP) started the
            # shared task scheduler with its default thread count, which threads 1 must match.
            h.setOptionValue("threads", 0)
            h.run()
        # getInfoValue: one field, ~1 us (getInfo copies the whole struct, ~25 us)
        iters = int(h.getInfoValue("simplex_iteration_count")[1])
        if h.getModelStatus() not in (
            highspy.HighsModelStatus.kOptimal,
            highspy.HighsModelStatus.kInfeasible,
        ):
            # A stale basis can derail the simplex after large bound changes: retry cold.
            h.clearSolver()
            h.setOptionValue("time_limit", h.getRunTime() + self._config.highs_time_limit)
            h.run()
            iters += int(h.getInfoValue("simplex_iteration_count")[1])
        ms = h.getModelStatus()
        if ms == highspy.HighsModelStatus.kOptimal:
            x = np.fromiter(h.getSolution().col_value, dtype=float, count=self.n)
            return CampcStatus.OPTIMAL, x, float(h.getObjectiveValue()), iters
        if ms == highspy.HighsModelStatus.kInfeasible:
            return CampcStatus.INFEASIBLE, np.empty(0), _INF, iters
        return CampcStatus.FAILED, np.empty(0), _INF, iters

    def _solve_osqp(self, col_lo, col_hi, row_lo, row_hi):
        lo = np.concatenate([row_lo, col_lo])
        hi = np.concatenate([row_hi, col_hi])
        if self._osqp is None:
            self._setup_osqp(lo, hi)
        else:
            self._osqp.update(l=lo, u=hi)
        res = self._osqp.solve(raise_error=False)
        st = osqp.SolverStatus
        val = res.info.status_val
        iters = int(res.info.iter)
        if val == st.OSQP_SOLVED and abs(res.info.duality_gap) <= self._config.osqp_gap_tol:
            status = CampcStatus.OPTIMAL
        elif val == st.OSQP_SOLVED:
            status = CampcStatus.INACCURATE  # feasible but optimality not certified
        elif val == st.OSQP_SOLVED_INACCURATE:
            status = CampcStatus.INACCURATE
        elif val in (st.OSQP_PRIMAL_INFEASIBLE, st.OSQP_PRIMAL_INFEASIBLE_INACCURATE):
            return CampcStatus.INFEASIBLE, np.empty(0), _INF, iters
        else:
            return CampcStatus.FAILED, np.empty(0), _INF, iters
        x = np.asarray(res.x, dtype=float)
        # An ADMM iterate may sit a hair outside the variable bounds: project onto them.
        x = np.clip(x, col_lo, col_hi)
        return status, x, float(self._c @ x), iters


# --------------------------------------------------------------------------- CA-MPC


class CampcSolver:
    """CA-MPC_j of eq. campc for one UAS, built once per ``(N, model, faces, prty)``.

    Parameters
    ----------
    model : DoubleIntegrator
        Dynamics and bounds.
    n_steps : int
        Horizon N (N+1 states).
    prty : {-1, +1}
        Priority of the UAS: -1 for UAS 1 (lower priority), +1 for UAS 2.
    faces : SeparationFaces, optional
        Faces ``H, g``; default the cube of half-width ``delta`` given per solve.
    config : CampcConfig, optional
        Backend and tolerances.
    n_others : int
        Room for this many further trajectories to keep apart from (an improvement
        beside the paper, for more than two UAS; 0: the paper's LP). Each has its own
        faces and slacks ``mu`` with weight ``config.others_weight`` in the objective; the
        rows of unused ones stay unbounded. ``CampcResult.slack`` stays the slack against
        ``x_avoid`` (Algorithm 1's test); ``others_slack`` reports the rest.

    Notes
    -----
    With ``faces=None`` the cube offsets ``g = -delta`` are taken from each solve's
    ``delta``; with explicit faces their offsets are used and ``delta`` is ignored.
    """

    def __init__(
        self,
        model: DoubleIntegrator,
        n_steps: int,
        prty: int,
        *,
        faces: SeparationFaces | None = None,
        config: CampcConfig | None = None,
        n_others: int = 0,
    ) -> None:
        if int(n_steps) < 1:
            raise ValueError(f"n_steps must be >= 1, got {n_steps!r}")
        if int(n_others) != n_others or n_others < 0:
            raise ValueError(f"n_others must be an int >= 0, got {n_others!r}")
        self.n_others = int(n_others)
        self.model = model
        self.n_steps = int(n_steps)
        self.prty = _check_prty(prty)
        self.config = config or CampcConfig()
        self._faces = faces
        normals = faces.normals if faces is not None else SeparationFaces.cube(1.0).normals
        self._normals = normals
        self.n_faces = normals.shape[0]
        n = self.n_steps
        self._nx = 6 * (n + 1)
        self._nu = 3 * n
        self._nl = n + 1
        self._nm = self.n_others * (n + 1)  # slacks of the other trajectories
        dyn = dynamics_block(model, n)
        dyn = sp.hstack([dyn, sp.csc_matrix((6 * n, self._nl + self._nm))], format="csc")
        # Separation rows: -prty H^i C x_k - lambda_k <= g^i - margin - prty H^i p_avoid,k.
        sel = position_selector(n, normals)
        lam = sp.kron(sp.eye(n + 1), np.ones((self.n_faces, 1)), format="csr")
        n_sep = sel.shape[0]
        zero_u = sp.csr_matrix((n_sep, self._nu))
        sep = sp.hstack(
            [-self.prty * sel, zero_u, -lam, sp.csr_matrix((n_sep, self._nm))], format="csc"
        )
        # Others, from this UAS' side: H^{d} (p'_k - p_other,k) <= g + mu_k.
        others = []
        for m in range(self.n_others):
            mu = sp.hstack(
                [
                    sp.csr_matrix((n_sep, self._nl + m * (n + 1))),
                    -lam,
                    sp.csr_matrix((n_sep, (self.n_others - m - 1) * (n + 1))),
                ],
                format="csr",
            )
            others.append(sp.hstack([sel, zero_u, mu], format="csc"))
        a = sp.vstack([dyn, sep, *others], format="csc")
        c = np.concatenate([np.zeros(self._nx + self._nu), self._lp_costs()])
        # Only the state bounds (tube, x_0) and the separation rows change per solve.
        self._lp = _LpSolver(a, c, self.config, np.arange(self._nx), np.arange(6 * n, a.shape[0]))
        self._n_dyn = 6 * n
        self._row_lo = np.concatenate(
            [np.zeros(6 * n), np.full(n_sep * (1 + self.n_others), -_INF)]
        )
        self._u_lo = np.tile(-model.u_max, n)
        self._u_hi = np.tile(model.u_max, n)
        self._steps = np.arange(n + 1)
        self._segment_margin = (
            segment_excursion(model.u_max, model.dt) if self.config.segment_separation else 0.0
        )
        self._lp_w = None
        if self.config.has_input_objective:
            self._build_input_objective(a)

    def _build_input_objective(self, a: sp.csc_matrix) -> None:
        """Second persistent LP: the faithful one plus the input terms and a slack cap.

        Extra columns ``p, q >= 0`` with ``u - p + q = u_plan`` (so ``|u - u_plan|_1 =
        p + q`` at the optimum, cost ``w_u``) and ``r+, r- >= 0`` with ``u_{k+1} - u_k -
        r+ + r- = 0`` (cost ``w_du``); one row ``sum_k lambda_k <= cap`` (``+inf`` for
        the weighted solve, ``optimum + lex_tol / 2`` for the lexicographic one). Splitting
        keeps one equality row per term instead of two inequalities.
        """
        cfg = self.config
        n, nu, nl = self.n_steps, self._nu, self._nl + self._nm
        m0, n0 = a.shape
        blocks_c, costs = [], []
        rows = []
        u_sel = sp.hstack(
            [sp.csr_matrix((nu, self._nx)), sp.eye(nu), sp.csr_matrix((nu, nl))], format="csr"
        )
        if cfg.input_weight > 0.0:
            blocks_c.append(2 * nu)
            costs += [np.full(2 * nu, cfg.input_weight)]
        nr = 3 * (n - 1) if cfg.input_rate_weight > 0.0 else 0
        if nr:
            blocks_c.append(2 * nr)
            costs += [np.full(2 * nr, cfg.input_rate_weight)]
        n_aux = sum(blocks_c)
        col = 0
        if cfg.input_weight > 0.0:
            aux = sp.lil_matrix((nu, n_aux))
            aux[:, col : col + nu] = -sp.eye(nu)
            aux[:, col + nu : col + 2 * nu] = sp.eye(nu)
            rows.append(sp.hstack([u_sel, aux.tocsr()], format="csr"))
            col += 2 * nu
        if nr:
            diff = sp.eye(n, k=1, format="csr")[: n - 1] - sp.eye(n, format="csr")[: n - 1]
            du = sp.hstack(
                [
                    sp.csr_matrix((nr, self._nx)),
                    sp.kron(diff, sp.eye(3), format="csr"),
                    sp.csr_matrix((nr, nl)),
                ],
                format="csr",
            )
            aux = sp.lil_matrix((nr, n_aux))
            aux[:, col : col + nr] = -sp.eye(nr)
            aux[:, col + nr : col + 2 * nr] = sp.eye(nr)
            rows.append(sp.hstack([du, aux.tocsr()], format="csr"))
        cap = np.zeros((1, n0 + n_aux))
        cap[0, self._nx + nu : self._nx + nu + nl] = self._lp_costs()
        rows.append(sp.csr_matrix(cap))
        aw = sp.vstack(
            [sp.hstack([a, sp.csc_matrix((m0, n_aux))], format="csr"), *rows], format="csc"
        )
        cw = np.concatenate([np.zeros(self._nx + nu), self._lp_costs(), *costs])
        self._n_aux = n_aux
        self._n_dev = nu if cfg.input_weight > 0.0 else 0
        self._n_rate = nr
        self._lp_w = _LpSolver(aw, cw, cfg, np.arange(self._nx), np.arange(6 * n, aw.shape[0]))

    def _lp_costs(self) -> np.ndarray:
        """Objective weights of the slack columns (lambda, then the others' mu)."""
        return np.concatenate([np.ones(self._nl), np.full(self._nm, self.config.others_weight)])

    def offsets(self, delta: float) -> np.ndarray:
        """(m,) offsets ``g`` used for a solve with this ``delta`` [m]."""
        if self._faces is not None:
            return self._faces.offsets
        return _cube_offsets(delta)

    def solve(
        self,
        x_plan: np.ndarray,
        x_avoid: np.ndarray,
        rho: float,
        decisions: np.ndarray,
        delta: float = 0.1,
        others=(),
        screen: bool = False,
    ) -> CampcResult:
        """Solve CA-MPC_j(x_plan, x_avoid, P_j, d, prty).

        Parameters
        ----------
        x_plan : (N+1, 6) array
            Planned states of this UAS [m, m/s]; the tube is around its positions and
            the initial state is ``x_plan[0]``.
        x_avoid : (N+1, 6) or (N+1, 3) array
            Trajectory to avoid (the other UAS's re-simulated plan or revision) [m].
        rho : float
            Tube radius [m], >= 0.
        decisions : (N+1,) int array
            Face index per step (:class:`Face` values for the cube).
        delta : float
            Minimum separation [m] (cube faces only).
        others : sequence of (positions, decisions)
            At most ``n_others`` further trajectories ((N+1, >=3) [m]) with their faces
            ((N+1,) ints), seen from this UAS: face ``d`` holds for ``p' - p_other``.
        screen : bool
            With an input objective: the first LP point that leaves slack against
            ``x_avoid`` is returned (``smoothed=False``), without the further LPs. For
            callers that only need to know whether ``d`` separates alone and solve again
            whatever they fly; a solve of zero slack is the full one.

        Returns
        -------
        CampcResult
        """
        t0 = time.perf_counter()
        n = self.n_steps
        x_plan = _check_states(x_plan, "x_plan", n)
        xa = np.asarray(x_avoid, dtype=float)
        if xa.ndim != 2 or xa.shape[0] != n + 1 or xa.shape[1] not in (3, 6):
            raise ValueError(
                f"x_avoid must have shape ({n + 1}, 6) or ({n + 1}, 3), got {xa.shape}"
            )
        if not np.all(np.isfinite(xa)):
            raise ValueError("x_avoid holds a non-finite value")
        p_avoid = xa[:, 0:3]
        rho = _check_radius(rho)
        d = check_decisions(decisions, n, self.n_faces)
        g = self.offsets(delta)

        x_lo, x_hi = state_bounds(self.model, x_plan, rho, self.config.feas_margin)
        col_lo = np.concatenate([x_lo, self._u_lo, np.zeros(self._nl + self._nm)])
        col_hi = np.concatenate([x_hi, self._u_hi, np.full(self._nl + self._nm, _INF)])
        margin = self.config.sep_margin + self._segment_margin
        others = self._check_others(others)
        # The other trajectories are seen from this UAS' side: prty -1 (p' - p_other).
        blocks = [self._row_bounds(d, p_avoid, self.prty, g, margin).ravel()]
        for m in range(self.n_others):
            if m < len(others):
                blocks.append(self._row_bounds(others[m][1], others[m][0], -1, g, margin).ravel())
            else:
                blocks.append(np.full((n + 1) * self.n_faces, _INF))
        row_hi = np.concatenate([np.zeros(self._n_dyn), *blocks])
        ctx = (x_plan, p_avoid, rho, d, g, t0, others)
        ended = None  # the column bounds with the terminal margin's
        if self.config.terminal_margin > 0.0:
            ended = (col_lo.copy(), col_hi.copy())
            self._bound_terminal(*ended, x_plan, rho)
        if self._lp_w is not None:
            return self._solve_smooth(col_lo, col_hi, row_hi, ctx, ended, screen)
        if ended is None:
            return self._solve_lp(self._lp, col_lo, col_hi, self._row_lo, row_hi, ctx)
        # The faithful LP with the margin: kept unless the LP without it has less slack.
        kept = self._solve_lp(self._lp, *ended, self._row_lo, row_hi, ctx)
        if kept.zero_slack:
            return kept
        free = self._solve_lp(self._lp, col_lo, col_hi, self._row_lo, row_hi, ctx)
        iters = kept.iterations + free.iterations
        if free.status.has_solution and (
            not kept.status.has_solution or free.slack < kept.slack - free.slack_tol
        ):
            return replace(free, lp_solves=2, iterations=iters)
        return replace(kept, lp_solves=2, iterations=iters, solve_time_s=free.solve_time_s)

    def _bound_terminal(self, lo, hi, x_plan, rho: float) -> None:
        """Tighten the step-N state columns' bounds in place (:attr:`CampcConfig.terminal_margin`).

        The velocity to end near is ``x_plan[N, 3:6]``: the caller puts the plan's there.
        """
        m = self.config.terminal_margin
        v = x_plan[-1, 3:6]
        i = 6 * self.n_steps  # the states come first, step-major
        r = max(rho - self.config.feas_margin - m, 0.0)
        lo[i : i + 3] = x_plan[-1, 0:3] - r
        hi[i : i + 3] = x_plan[-1, 0:3] + r
        v_hi = np.minimum(hi[i + 3 : i + 6], v + m)
        lo[i + 3 : i + 6] = np.minimum(np.maximum(lo[i + 3 : i + 6], v - m), v_hi)
        hi[i + 3 : i + 6] = v_hi

    def _solve_lp(self, lp, col_lo, col_hi, row_lo, row_hi, ctx, slack_part=False):
        """One LP solve, re-simulated; an OSQP point failing the check goes to HiGHS."""
        status, x, obj, iters, used = lp.solve(col_lo, col_hi, row_lo, row_hi)
        if slack_part and status.has_solution:
            obj = self._slack_part(x)
        res = self._finish(status, x, obj, iters, used, *ctx)
        if (
            res.status is CampcStatus.INACCURATE
            and used is LpBackend.OSQP
            and (self.config.osqp_fallback)
        ):
            # The ADMM point failed the re-simulation check: let the simplex answer.
            status, x, obj, it2 = lp.solve_highs(col_lo, col_hi, row_lo, row_hi)
            if slack_part and status.has_solution:
                obj = self._slack_part(x)
            res = self._finish(status, x, obj, iters + it2, LpBackend.HIGHS, *ctx)
        return res

    def _row_bounds(self, d, p_other, prty: int, g, margin: float) -> np.ndarray:
        """(N+1, faces) upper bounds of the separation rows against one trajectory.

        Row ``(k, i)`` is ``-prty H^i p'_k - slack_k <= g^i - margin - prty H^i p_other,k``;
        only the face ``d_k`` (and, with segment separation, ``d_{k-1}``) is bounded.
        """
        hi = np.full((self.n_steps + 1, self.n_faces), _INF)
        hi[self._steps, d] = (
            g[d] - margin - prty * np.einsum("ki,ki->k", self._normals[d], p_other)
        )
        if self.config.segment_separation:
            # Step k also keeps the face of segment [k-1, k]: a finite bound on that row.
            k, dp = self._steps[1:], d[:-1]
            prev = g[dp] - margin - prty * np.einsum("ki,ki->k", self._normals[dp], p_other[1:])
            hi[k, dp] = np.minimum(hi[k, dp], prev)
        return hi

    def _exact_slacks(self, d, p_other, p, prty: int, g) -> np.ndarray:
        """(N+1,) exact slacks of positions ``p`` against ``p_other`` (no margins)."""
        lam = np.maximum(0.0, prty * np.einsum("ki,ki->k", self._normals[d], p_other - p) - g[d])
        if self.config.segment_separation:
            dp = d[:-1]
            rel = p_other[1:] - p[1:]
            prev = prty * np.einsum("ki,ki->k", self._normals[dp], rel) - g[dp]
            lam[1:] = np.maximum(lam[1:], prev)
        return lam

    def _slack_part(self, x: np.ndarray) -> float:
        i = self._nx + self._nu
        return float(x[i : i + self._nl + self._nm] @ self._lp_costs())

    def _check_others(self, others) -> list[tuple[np.ndarray, np.ndarray]]:
        others = list(others)
        if len(others) > self.n_others:
            raise ValueError(
                f"others: at most {self.n_others} trajectories (n_others), got {len(others)}"
            )
        out = []
        for i, (pos, dec) in enumerate(others):
            po = np.asarray(pos, dtype=float)
            if po.ndim != 2 or po.shape[0] != self.n_steps + 1 or po.shape[1] < 3:
                raise ValueError(f"others[{i}] positions must be ({self.n_steps + 1}, 3+)")
            if not np.all(np.isfinite(po[:, 0:3])):
                raise ValueError(f"others[{i}] positions hold a non-finite value")
            out.append((po[:, 0:3], check_decisions(dec, self.n_steps, self.n_faces)))
        return out

    def _solve_smooth(self, col_lo, col_hi, row_hi, ctx, ended=None, screen=False) -> CampcResult:
        """Slack optimum of the faithful LP, then the input objective (exactly, see below).

        ``ended``: the column bounds with the terminal margin
        (:attr:`CampcConfig.terminal_margin`), or None. The weighted LPs below try them
        first and the faithful one never uses them, so the margin is kept wherever a
        slack-optimal point meets it (one more LP where none does) and costs no slack.

        ``WEIGHTED``: the weighted LP first. Its solution is accepted when its exact
        slack is zero: no trajectory has less slack, and among the zero-slack ones it
        minimises the input terms (``S_w + w U_w <= 0 + w U`` for any of them), so it is
        the lexicographic optimum. Otherwise, and always for ``LEXICOGRAPHIC``: the
        faithful LP gives the optimum ``S*`` (a weighted point already within the
        tolerance of ``S*`` is accepted then); the weighted LP with ``sum lambda <= S* +
        lex_tol / 2`` then minimises the input terms over the slack-optimal set. Its answer
        is kept if it is slack-optimal as :func:`_slack_optimal` says (LP slack within
        ``lex_tol``, zero exact slack against ``x_avoid`` kept); else the faithful
        solution is returned (``smoothed=False``). A smooth answer is only ever taken
        with status OPTIMAL (re-simulation inside tube and bounds). ``screen``: the first
        point that leaves slack against ``x_avoid`` is returned as it is (the weighted one
        may leave slack where the faithful LP has none: a screen can miss a separation,
        never report one that the full solve would not find).
        """
        cfg = self.config
        x_plan = ctx[0]
        u_plan = self.model.plan_inputs(x_plan).ravel()

        def with_aux(lo, hi):
            return (
                np.concatenate([lo, np.zeros(self._n_aux)]),
                np.concatenate([hi, np.full(self._n_aux, _INF)]),
            )

        free = with_aux(col_lo, col_hi)
        bounds = [with_aux(*ended), free] if ended is not None else [free]
        rl = np.concatenate([self._row_lo, u_plan[: self._n_dev], np.zeros(self._n_rate), [-_INF]])
        rh = np.concatenate([row_hi, u_plan[: self._n_dev], np.zeros(self._n_rate), [_INF]])
        solves, iters = 0, 0
        if cfg.smooth_method is SmoothMethod.WEIGHTED:
            rw = self._solve_lp(self._lp_w, *bounds[0], rl, rh, ctx, slack_part=True)
            solves, iters = 1, rw.iterations
            if rw.status is CampcStatus.OPTIMAL and _total_slack(rw) <= rw.slack_tol:
                return replace(rw, lp_solves=1, smoothed=True)
            if screen and rw.status.has_solution and not rw.zero_slack:
                return replace(rw, lp_solves=1)  # slack against x_avoid left: screened out
        rp = self._solve_lp(self._lp, col_lo, col_hi, self._row_lo, row_hi, ctx)
        solves += 1
        iters += rp.iterations
        if not rp.status.has_solution:
            return replace(rp, lp_solves=solves, iterations=iters)
        # An ADMM optimum is certified only to osqp_gap_tol, a simplex one to lex_tol.
        tol = cfg.lex_tol if rp.backend is LpBackend.HIGHS else max(cfg.lex_tol, cfg.osqp_gap_tol)
        if (
            cfg.smooth_method is SmoothMethod.WEIGHTED
            and rw.status is CampcStatus.OPTIMAL
            and _slack_optimal(rw, rp, 0.5 * tol)
        ):
            # The weights did not leak: the weighted point has the optimal slack, so it
            # minimises the input terms among the slack-optimal points (same argument).
            return replace(
                rw,
                lp_solves=solves,
                iterations=iters,
                smoothed=True,
                solve_time_s=time.perf_counter() - ctx[5],
            )
        if screen and not rp.zero_slack:
            return replace(rp, lp_solves=solves, iterations=iters)
        # Half the allowance for the LP, half for round-off of the exact slacks.
        rh[-1] = rp.lp_objective + 0.5 * tol
        for cl, ch in bounds:
            rc = self._solve_lp(self._lp_w, cl, ch, rl, rh, ctx, slack_part=True)
            solves += 1
            iters += rc.iterations
            if rc.status is CampcStatus.OPTIMAL and _slack_optimal(rc, rp, tol):
                return replace(rc, lp_solves=solves, iterations=iters, smoothed=True)
        return replace(
            rp, lp_solves=solves, iterations=iters, solve_time_s=time.perf_counter() - ctx[5]
        )

    def _finish(
        self, status, x, obj, iters, used, x_plan, p_avoid, rho, d, g, t0, others=()
    ) -> CampcResult:
        n = self.n_steps
        model = self.model
        if not status.has_solution:
            nan_states = np.full((n + 1, 6), np.nan)
            return CampcResult(
                status=status,
                slack=_INF,
                lambdas=np.full(n + 1, _INF),
                lp_objective=obj,
                states=nan_states,
                inputs=np.full((n, 3), np.nan),
                tube_violation=_INF,
                velocity_violation=_INF,
                iterations=iters,
                solve_time_s=time.perf_counter() - t0,
                slack_tol=self.config.slack_tol,
                backend=used,
            )
        u = x[self._nx : self._nx + self._nu].reshape(n, 3)
        u, states = _clip_and_simulate(model, x_plan[0], u)
        p = states[:, 0:3]
        lam = self._exact_slacks(d, p_avoid, p, self.prty, g)
        tube_v = float(np.max(np.abs(p - x_plan[:, 0:3])) - rho)
        vel_v = float(np.max(np.abs(states[1:, 3:6]) - model.v_max))
        if max(tube_v, vel_v) > self.config.feas_tol:
            status = CampcStatus.INACCURATE
        dev = float(np.abs(u - model.plan_inputs(x_plan)).sum())
        tv = float(np.abs(np.diff(u, axis=0)).sum())
        others_slack = float(sum(self._exact_slacks(do, po, p, -1, g).sum() for po, do in others))
        return CampcResult(
            status=status,
            slack=float(lam.sum()),
            lambdas=lam,
            lp_objective=obj,
            states=states,
            inputs=u,
            tube_violation=max(0.0, tube_v),
            velocity_violation=max(0.0, vel_v),
            iterations=iters,
            solve_time_s=time.perf_counter() - t0,
            slack_tol=self.config.slack_tol,
            backend=used,
            input_deviation=dev,
            input_variation=tv,
            others_slack=others_slack,
        )


@dataclass(frozen=True)
class JointLpResult:
    """Solution of the joint LP (both UAS, decisions fixed).

    Attributes
    ----------
    status : CampcStatus
        As for the CA-MPC.
    slack : float
        Exact slack sum of the re-simulated pair [m].
    lambdas : (N+1,) array
        Exact per-step slacks ``max(0, H^{d_k}(p1_k - p2_k) - g^{d_k})`` [m].
    states1, states2 : (N+1, 6) arrays
        Re-simulated trajectories [m, m/s].
    inputs1, inputs2 : (N, 3) arrays
        Accelerations [m/s^2].
    iterations : int
        Solver iterations.
    solve_time_s : float
        Wall clock of the call [s].
    slack_tol : float
        Tolerance of :attr:`zero_slack` [m].
    backend : LpBackend or None
        The solver that produced the solution.
    """

    status: CampcStatus
    slack: float
    lambdas: np.ndarray
    states1: np.ndarray
    states2: np.ndarray
    inputs1: np.ndarray
    inputs2: np.ndarray
    iterations: int
    solve_time_s: float
    slack_tol: float = 1e-9
    backend: LpBackend | None = None

    @property
    def zero_slack(self) -> bool:
        """Exact slack sum within ``slack_tol``."""
        return self.status.has_solution and self.slack <= self.slack_tol


class JointLpSolver:
    """Both UAS re-plan together for fixed decisions ``d`` (the MILP with fixed binaries).

    ``min sum_k lambda_k`` s.t. both tubes, dynamics, bounds and
    ``H^{d_k} C (x'_1,k - x'_2,k) <= g^{d_k} - margin + lambda_k``. An improvement beside
    the paper's sequential CA-MPCs: it is still an LP, and it finds zero slack whenever
    any pair of trajectories in the tubes keeps the faces ``d``.
    """

    def __init__(
        self,
        model: DoubleIntegrator,
        n_steps: int,
        *,
        faces: SeparationFaces | None = None,
        config: CampcConfig | None = None,
    ) -> None:
        if int(n_steps) < 1:
            raise ValueError(f"n_steps must be >= 1, got {n_steps!r}")
        self.model = model
        self.n_steps = n = int(n_steps)
        self.config = config or CampcConfig()
        self._faces = faces
        normals = faces.normals if faces is not None else SeparationFaces.cube(1.0).normals
        self._normals = normals
        self.n_faces = m = normals.shape[0]
        self._nx = 6 * (n + 1)
        self._nu = 3 * n
        self._nxu = self._nx + self._nu
        nl = n + 1
        dyn = dynamics_block(model, n)
        z = sp.csc_matrix(dyn.shape)
        zl = sp.csc_matrix((6 * n, nl))
        dyn2 = sp.vstack([sp.hstack([dyn, z, zl]), sp.hstack([z, dyn, zl])], format="csc")
        sel = position_selector(n, normals)
        zu = sp.csr_matrix((sel.shape[0], self._nu))
        lam = sp.kron(sp.eye(nl), np.ones((m, 1)), format="csr")
        sep = sp.hstack([sel, zu, -sel, zu, -lam], format="csc")
        a = sp.vstack([dyn2, sep], format="csc")
        c = np.concatenate([np.zeros(2 * self._nxu), np.ones(nl)])
        cols = np.concatenate([np.arange(self._nx), self._nxu + np.arange(self._nx)])
        self._lp = _LpSolver(a, c, self.config, cols, np.arange(12 * n, a.shape[0]))
        self._n_dyn = 12 * n
        self._row_lo = np.concatenate([np.zeros(12 * n), np.full(sel.shape[0], -_INF)])
        self._u_lo = np.tile(-model.u_max, n)
        self._u_hi = np.tile(model.u_max, n)
        self._steps = np.arange(nl)

    def solve(self, case, decisions: np.ndarray) -> JointLpResult:
        """Solve for a :class:`~l2f_deconflict.case.ConflictCase` and decisions (N+1,)."""
        t0 = time.perf_counter()
        n = self.n_steps
        if not hasattr(case, "x1") or not hasattr(case, "n_steps"):
            raise ValueError(f"case must be a ConflictCase, got {type(case).__name__}")
        if case.n_steps != n:
            raise ValueError(f"case.n_steps must be {n}, got {case.n_steps}")
        d = check_decisions(decisions, n, self.n_faces)
        g = self._faces.offsets if self._faces is not None else _cube_offsets(case.delta)
        lo1, hi1 = state_bounds(self.model, case.x1, case.rho1, self.config.feas_margin)
        lo2, hi2 = state_bounds(self.model, case.x2, case.rho2, self.config.feas_margin)
        nl = n + 1
        col_lo = np.concatenate([lo1, self._u_lo, lo2, self._u_lo, np.zeros(nl)])
        col_hi = np.concatenate([hi1, self._u_hi, hi2, self._u_hi, np.full(nl, _INF)])
        sep_hi = np.full((nl, self.n_faces), _INF)
        sep_hi[self._steps, d] = g[d] - self.config.sep_margin
        row_hi = np.concatenate([np.zeros(self._n_dyn), sep_hi.ravel()])
        status, x, _, iters, used = self._lp.solve(col_lo, col_hi, self._row_lo, row_hi)
        res = self._finish(status, x, iters, used, case, d, g, t0)
        if (
            res.status is CampcStatus.INACCURATE
            and used is LpBackend.OSQP
            and (self.config.osqp_fallback)
        ):
            status, x, _, it2 = self._lp.solve_highs(col_lo, col_hi, self._row_lo, row_hi)
            res = self._finish(status, x, iters + it2, LpBackend.HIGHS, case, d, g, t0)
        return res

    def _finish(self, status, x, iters, used, case, d, g, t0) -> JointLpResult:
        n = self.n_steps
        nl = n + 1
        nan6 = np.full((nl, 6), np.nan)
        nan3 = np.full((n, 3), np.nan)
        if not status.has_solution:
            return JointLpResult(
                status,
                _INF,
                np.full(nl, _INF),
                nan6,
                nan6,
                nan3,
                nan3,
                iters,
                time.perf_counter() - t0,
                self.config.slack_tol,
                used,
            )
        u1 = x[self._nx : self._nxu].reshape(n, 3)
        u2 = x[self._nxu + self._nx : 2 * self._nxu].reshape(n, 3)
        u1, s1 = _clip_and_simulate(self.model, case.x1[0], u1)
        u2, s2 = _clip_and_simulate(self.model, case.x2[0], u2)
        hd = self._normals[d]
        lam = np.maximum(0.0, np.einsum("ki,ki->k", hd, s1[:, 0:3] - s2[:, 0:3]) - g[d])
        viol = max(
            float(np.max(np.abs(s1[:, 0:3] - case.x1[:, 0:3])) - case.rho1),
            float(np.max(np.abs(s2[:, 0:3] - case.x2[:, 0:3])) - case.rho2),
            float(np.max(np.abs(s1[1:, 3:6]) - self.model.v_max)),
            float(np.max(np.abs(s2[1:, 3:6]) - self.model.v_max)),
        )
        if viol > self.config.feas_tol:
            status = CampcStatus.INACCURATE
        return JointLpResult(
            status,
            float(lam.sum()),
            lam,
            s1,
            s2,
            u1,
            u2,
            iters,
            time.perf_counter() - t0,
            self.config.slack_tol,
            used,
        )
