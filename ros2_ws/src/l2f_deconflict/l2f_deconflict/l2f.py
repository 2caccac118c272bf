"""Algorithm 1 of the paper (Learning-to-Fly), the resolution record and the exact check.

Algorithm 1, as implemented by :func:`run_algorithm1`:

1. ``d`` from a conflict-resolution policy.
2. UAS 1 (lower priority, ``prty = -1``) solves CA-MPC_1 against UAS 2's *re-simulated*
   plan (what UAS 2 flies if it keeps its plan, see the scenario spec).
3. If UAS 1's exact slack sum is zero (within ``CampcConfig.slack_tol``, 1e-9 m by
   default, on slacks recomputed from the re-simulated trajectory): Done, UAS 2 keeps
   its plan (``u2 = model.plan_inputs(x2)``).
4. Otherwise UAS 2 (``prty = +1``) solves CA-MPC_2 against UAS 1's revised trajectory;
   zero slack: Done.
5. Otherwise the exact check ``|p1_k - p2_k|_inf >= delta`` for all k decides Done / Fail.

A CA-MPC that returns no solution (infeasible tube, solver failure) leaves its UAS on
its plan; Algorithm 1 then goes on, and the status says ``SOLVER_FAILED`` unless the
final check still separates.

Every :class:`Resolution` carries the pipeline's own verdict ``separated`` from
:func:`final_check`: positions re-simulated from the initial states with the applied
inputs are at least delta apart (exactly, no tolerance) at every step, inside both
tubes (tolerance 1e-6 m), with ``|u| <= u_max`` and ``|v| <= v_max`` (tolerance 1e-6).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from l2f_core.geometry import continuous_separation, separation_inf
from l2f_core.model import DoubleIntegrator
from l2f_deconflict.campc import CampcConfig, CampcResult, CampcSolver, check_decisions
from l2f_deconflict.case import ConflictCase
from l2f_deconflict.tubes import TUBE_TOL


class ResolutionStatus(Enum):
    """How a pipeline ended.

    ``SEPARATED_BY_UAS1``: CA-MPC_1 had zero slack, UAS 2 kept its plan.
    ``SEPARATED_BY_UAS2``: CA-MPC_2 had zero slack.
    ``SEPARATED_JOINTLY``: neither had zero slack but the exact check passed (Algorithm 1's
    third branch), or a joint method (joint LP, MILP) separated both UAS.
    ``NOT_SEPARATED``: the exact check failed (Algorithm 1's "Fail"; for the MILP: proved
    infeasible).
    ``SOLVER_FAILED``: a solver returned no usable solution and the check failed.
    """

    SEPARATED_BY_UAS1 = "separated_by_uas1"
    SEPARATED_BY_UAS2 = "separated_by_uas2"
    SEPARATED_JOINTLY = "separated_jointly"
    NOT_SEPARATED = "not_separated"
    SOLVER_FAILED = "solver_failed"


@dataclass(frozen=True)
class Resolution:
    """One conflict after a pipeline.

    Attributes
    ----------
    policy : str
        Name of the pipeline that produced it.
    status : ResolutionStatus
        See :class:`ResolutionStatus`.
    separated : bool
        Verdict of :func:`final_check` on ``u1``, ``u2``.
    decisions : (N+1,) int array
        Face values 0..5 used.
    u1, u2 : (N, 3) arrays
        Accelerations applied [m/s^2]; a UAS that keeps its plan applies
        ``model.plan_inputs(x_plan)``.
    x1, x2 : (N+1, 6) arrays
        States re-simulated from ``case.x1[0]``, ``case.x2[0]`` with ``u1``, ``u2``.
    slack1, slack2 : float
        Exact slack sum of each CA-MPC [m] (0.0 if not run, inf if it returned no
        solution; a joint LP reports its slack in ``slack1``).
    time_s : float
        Wall clock of conflict resolution + CA-MPC(s) for the case [s].
    notes : tuple of str
        Free-form remarks (fallbacks taken, solver statuses).
    min_separation : float
        ``min_k |p1_k - p2_k|_inf`` of ``x1``, ``x2`` [m].
    """

    policy: str
    status: ResolutionStatus
    separated: bool
    decisions: np.ndarray
    u1: np.ndarray
    u2: np.ndarray
    x1: np.ndarray
    x2: np.ndarray
    slack1: float
    slack2: float
    time_s: float
    notes: tuple[str, ...] = field(default=())
    min_separation: float = float("nan")


@dataclass(frozen=True)
class FinalCheck:
    """Exact check of a pair of input sequences.

    Attributes
    ----------
    separated : bool
        All conditions below hold.
    min_separation : float
        ``min_k |p1_k - p2_k|_inf`` [m] (must be >= delta); between the samples too when
        ``case.between_samples``.
    tube_excess1, tube_excess2 : float
        ``max_k |p_j,k - planned p_j,k|_inf - rho_j`` [m] (must be <= tol).
    input_excess : float
        ``max |u| - u_max`` over both UAS [m/s^2] (must be <= tol).
    velocity_excess : float
        ``max |v| - v_max`` over both UAS [m/s] (must be <= tol).
    """

    separated: bool
    min_separation: float
    tube_excess1: float
    tube_excess2: float
    input_excess: float
    velocity_excess: float


def final_check(
    case: ConflictCase,
    model: DoubleIntegrator,
    u1: np.ndarray,
    u2: np.ndarray,
    tol: float = TUBE_TOL,
) -> tuple[FinalCheck, np.ndarray, np.ndarray]:
    """Re-simulate both UAS and check separation, tubes and bounds.

    Parameters
    ----------
    case : ConflictCase
        The conflict.
    model : DoubleIntegrator
        Dynamics and bounds.
    u1, u2 : (N, 3) arrays
        Accelerations [m/s^2].
    tol : float
        Tolerance of tube, input and velocity bounds [m, m/s^2, m/s]; separation has none.

    Returns
    -------
    (FinalCheck, x1, x2) with the re-simulated (N+1, 6) states.
    """
    n = case.n_steps
    u1 = np.asarray(u1, dtype=float)
    u2 = np.asarray(u2, dtype=float)
    for name, u in (("u1", u1), ("u2", u2)):
        if u.shape != (n, 3):
            raise ValueError(f"{name} must have shape ({n}, 3), got {u.shape}")
        if not np.all(np.isfinite(u)):
            raise ValueError(f"{name} holds a non-finite value")
    x1 = model.simulate(case.x1[0], u1)
    x2 = model.simulate(case.x2[0], u2)
    if case.between_samples:
        sep = float(np.min(continuous_separation(x1, x2, case.dt)))
    else:
        sep = float(np.min(separation_inf(x1[:, 0:3], x2[:, 0:3])))
    t1 = float(np.max(np.abs(x1[:, 0:3] - case.x1[:, 0:3])) - case.rho1)
    t2 = float(np.max(np.abs(x2[:, 0:3] - case.x2[:, 0:3])) - case.rho2)
    ue = float(max(np.max(np.abs(u1) - model.u_max), np.max(np.abs(u2) - model.u_max)))
    ve = float(
        max(np.max(np.abs(x1[:, 3:6]) - model.v_max), np.max(np.abs(x2[:, 3:6]) - model.v_max))
    )
    ok = sep >= case.delta and t1 <= tol and t2 <= tol and ue <= tol and ve <= tol
    return FinalCheck(bool(ok), sep, t1, t2, ue, ve), x1, x2


def check_case_model(case, model: DoubleIntegrator) -> ConflictCase:
    """Validate that ``case`` is a ConflictCase sampled at ``model.dt``."""
    if not isinstance(case, ConflictCase):
        raise ValueError(f"case must be a ConflictCase, got {type(case).__name__}")
    if abs(case.dt - model.dt) > 1e-12:
        raise ValueError(f"case.dt {case.dt!r} differs from model.dt {model.dt!r}")
    return case


@dataclass(frozen=True)
class Algorithm1Outcome:
    """Raw outcome of :func:`run_algorithm1` (before packing into a Resolution).

    Attributes
    ----------
    status : ResolutionStatus
        Branch taken (see :class:`ResolutionStatus`).
    u1, u2 : (N, 3) arrays
        Inputs applied [m/s^2].
    campc1, campc2 : CampcResult or None
        The CA-MPC solutions (``campc2`` is None when UAS 1 alone separated).
    notes : tuple of str
        Remarks on solver failures.
    """

    status: ResolutionStatus
    u1: np.ndarray
    u2: np.ndarray
    campc1: CampcResult
    campc2: CampcResult | None
    notes: tuple[str, ...]


class CampcPair:
    """The two UAS's CA-MPC solvers, one per horizon N (UAS 1: prty -1, UAS 2: +1)."""

    def __init__(self, model: DoubleIntegrator, config: CampcConfig | None = None) -> None:
        self.model = model
        self.config = config or CampcConfig()
        self._by_n: dict[int, tuple[CampcSolver, CampcSolver]] = {}

    def get(self, n_steps: int) -> tuple[CampcSolver, CampcSolver]:
        """Solvers for horizon ``n_steps``, built on first use."""
        if n_steps not in self._by_n:
            self._by_n[n_steps] = (
                CampcSolver(self.model, n_steps, -1, config=self.config),
                CampcSolver(self.model, n_steps, +1, config=self.config),
            )
        return self._by_n[n_steps]


def run_algorithm1(
    case: ConflictCase, decisions: np.ndarray, solvers: CampcPair
) -> Algorithm1Outcome:
    """Algorithm 1 (module docstring) for given decisions.

    Parameters
    ----------
    case : ConflictCase
        The conflict.
    decisions : (N+1,) int array
        Face values from the conflict-resolution step.
    solvers : CampcPair
        Persistent CA-MPC solvers (reused across cases for warm starts).

    Returns
    -------
    Algorithm1Outcome
    """
    model = solvers.model
    n = case.n_steps
    d = check_decisions(decisions, n)
    s1, s2 = solvers.get(n)
    notes: list[str] = []
    u1_plan = model.plan_inputs(case.x1)
    u2_plan = model.plan_inputs(case.x2)
    x2_replay = model.simulate(case.x2[0], u2_plan)
    r1 = s1.solve(case.x1, x2_replay, case.rho1, d, case.delta)
    if r1.status.has_solution:
        u1, x1_new = r1.inputs, r1.states
    else:
        notes.append(f"CA-MPC_1 {r1.status.value}: UAS 1 keeps its plan")
        u1, x1_new = u1_plan, model.simulate(case.x1[0], u1_plan)
    if r1.zero_slack:
        return Algorithm1Outcome(
            ResolutionStatus.SEPARATED_BY_UAS1, u1, u2_plan, r1, None, tuple(notes)
        )
    r2 = s2.solve(case.x2, x1_new, case.rho2, d, case.delta)
    if r2.status.has_solution:
        u2 = r2.inputs
    else:
        notes.append(f"CA-MPC_2 {r2.status.value}: UAS 2 keeps its plan")
        u2 = u2_plan
    if r2.zero_slack:
        status = ResolutionStatus.SEPARATED_BY_UAS2
    else:
        x2_new = r2.states if r2.status.has_solution else x2_replay
        sep = np.min(separation_inf(x1_new[:, 0:3], x2_new[:, 0:3]))
        if sep >= case.delta:
            status = ResolutionStatus.SEPARATED_JOINTLY
        elif not (r1.status.has_solution and r2.status.has_solution):
            status = ResolutionStatus.SOLVER_FAILED
        else:
            status = ResolutionStatus.NOT_SEPARATED
    return Algorithm1Outcome(status, u1, u2, r1, r2, tuple(notes))


def make_resolution(
    name: str,
    case: ConflictCase,
    model: DoubleIntegrator,
    status: ResolutionStatus,
    decisions: np.ndarray,
    u1: np.ndarray,
    u2: np.ndarray,
    slack1: float,
    slack2: float,
    time_s: float,
    notes: tuple[str, ...] = (),
) -> Resolution:
    """Pack a Resolution, re-simulating both UAS and running :func:`final_check`."""
    chk, x1, x2 = final_check(case, model, u1, u2)
    d = np.asarray(decisions, dtype=np.int64).copy()
    arrays = [d, np.array(u1, dtype=float), np.array(u2, dtype=float), x1, x2]
    for a in arrays:
        a.setflags(write=False)
    return Resolution(
        policy=name,
        status=status,
        separated=chk.separated,
        decisions=arrays[0],
        u1=arrays[1],
        u2=arrays[2],
        x1=arrays[3],
        x2=arrays[4],
        slack1=float(slack1),
        slack2=float(slack2),
        time_s=float(time_s),
        notes=tuple(notes),
        min_separation=chk.min_separation,
    )


class L2fPipeline:
    """Algorithm 1 driven by a conflict-resolution policy (the paper's L2F and baselines).

    Parameters
    ----------
    name : str
        Name reported in each Resolution.
    policy : ConflictResolutionPolicy
        Supplies ``d``.
    model : DoubleIntegrator
        Dynamics and bounds.
    config : CampcConfig, optional
        CA-MPC backend and tolerances.
    """

    def __init__(
        self, name: str, policy, model: DoubleIntegrator, config: CampcConfig | None = None
    ):
        self.name = name
        self.policy = policy
        self.model = model
        self.solvers = CampcPair(model, config)

    def resolve(self, case: ConflictCase) -> Resolution:
        """Run the policy then Algorithm 1 on one conflict."""
        case = check_case_model(case, self.model)
        t0 = time.perf_counter()
        d = self.policy.decide(case)
        out = run_algorithm1(case, d, self.solvers)
        elapsed = time.perf_counter() - t0
        notes = list(out.notes)
        if getattr(self.policy, "last_fell_back", False):
            notes.insert(0, f"{self.policy.name} policy had no solution: fallback decisions")
        return make_resolution(
            self.name,
            case,
            self.model,
            out.status,
            d,
            out.u1,
            out.u2,
            out.campc1.slack,
            out.campc2.slack if out.campc2 is not None else 0.0,
            elapsed,
            tuple(notes),
        )
