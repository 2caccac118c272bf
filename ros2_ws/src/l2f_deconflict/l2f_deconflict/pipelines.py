"""End-to-end deconfliction pipelines: conflict -> :class:`~l2f_deconflict.l2f.Resolution`.

The classes and decision searches behind the pipeline names of
:mod:`l2f_deconflict.registry` (which builds them by name). Faithful to the paper
(decisions fed to Algorithm 1's two sequential CA-MPCs):

* ``random``, ``greedy``: the paper's baselines;
* ``milp``: MILP-oracle decisions through Algorithm 1 (greedy where the MILP is infeasible);
* ``milp-central``: the centralised MILP's own trajectories.

Improvements, beside the faithful versions:

* ``greedy-joint``: greedy decisions, then one *joint* LP in which both UAS move at once
  for those decisions (the MILP with its binaries fixed; still an LP). It reaches zero
  slack whenever any pair of trajectories in the tubes keeps the faces ``d``, which the
  sequential CA-MPCs do not guarantee.
* ``greedy-plus``: Algorithm 1 with greedy decisions; if that does not separate, a
  cascade of joint LPs (:class:`PlusPipeline`): the same decisions; then up to four
  *repair* rounds, each replacing the face at every step left with slack by the best
  other face of the joint LP's own ``z'`` (:func:`repair_decisions`); then *bridges*
  over every flip between opposite faces of one axis (:func:`bridge_candidates`); then
  one face held over the whole conflict window (:func:`window_candidates`). Greedy's
  per-step choice flips e.g. Y_NEG -> Y_POS where ``z`` passes near zero, which no
  trajectory in a thin tube can follow; the MILP goes around through a perpendicular
  face, and so does the repair. It stops at the first exact separation, so it
  separates every case greedy does, at greedy's cost there.

* ``greedy-plus-seq``: the same cascade with every attempt made by Algorithm 1's two
  sequential CA-MPCs instead of the joint LP: decentralised, like the paper's scheme.

* ``greedy-smooth``: ``greedy`` (Algorithm 1, the same decisions and branches) with
  CA-MPCs that, among the slack-optimal solutions, minimise ``sum_k |u_k - u_plan,k|_1``
  (:meth:`CampcConfig.smooth`); the paper's LP returns vertex inputs that jump between
  ``+-u_max`` from one step to the next, which a real controller cannot follow.
  ``greedy-smooth-rate`` adds ``w_du sum_k |u_{k+1} - u_k|_1``. Given a ``campc_config``
  without input weights, these factories add the preset weights.

:class:`PlusPipeline` takes any policy, so the learned policy is wrapped the same way
(``lstm-plus``, ``lstm-plus-seq``).

Every pipeline ends with the exact check of :func:`~l2f_deconflict.l2f.final_check`.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Protocol, runtime_checkable

import numpy as np

from l2f_core.geometry import face_margins
from l2f_core.model import DoubleIntegrator
from l2f_deconflict.campc import CampcConfig, JointLpResult, JointLpSolver
from l2f_deconflict.case import ConflictCase
from l2f_deconflict.l2f import (
    L2fPipeline,
    Resolution,
    ResolutionStatus,
    check_case_model,
    final_check,
    make_resolution,
    run_algorithm1,
)
from l2f_deconflict.milp import MilpConfig, MilpStatus, prune, solve_milp
from l2f_deconflict.policies import greedy_decisions


@runtime_checkable
class Pipeline(Protocol):
    """A named conflict-resolution + collision-avoidance scheme."""

    name: str

    def resolve(self, case: ConflictCase) -> Resolution:
        """Resolve one conflict."""
        ...


class _JointSolvers:
    """Joint LP solvers per horizon N."""

    def __init__(self, model: DoubleIntegrator, config: CampcConfig) -> None:
        self.model = model
        self.config = config
        self._by_n: dict[int, JointLpSolver] = {}

    def get(self, n_steps: int) -> JointLpSolver:
        if n_steps not in self._by_n:
            self._by_n[n_steps] = JointLpSolver(self.model, n_steps, config=self.config)
        return self._by_n[n_steps]


class MilpCentralPipeline:
    """The centralised MILP's own trajectories (``milp-central``).

    Where the MILP has no solution both UAS keep their plans and the decisions reported
    are greedy ones; ``status`` is NOT_SEPARATED (proved infeasible) or SOLVER_FAILED.
    """

    def __init__(self, name: str, model: DoubleIntegrator, config: MilpConfig) -> None:
        self.name = name
        self.model = model
        self.config = config

    def resolve(self, case: ConflictCase) -> Resolution:
        """Solve the MILP and check its trajectories exactly."""
        case = check_case_model(case, self.model)
        t0 = time.perf_counter()
        res = solve_milp(case, self.model, config=self.config)
        elapsed = time.perf_counter() - t0
        notes = [f"MILP {res.status.value}, {res.n_binaries} binaries"]
        if res.feasible:
            u1, u2, d = res.inputs1, res.inputs2, res.decisions
            status = ResolutionStatus.SEPARATED_JOINTLY
        else:
            u1 = self.model.plan_inputs(case.x1)
            u2 = self.model.plan_inputs(case.x2)
            d = greedy_decisions(case.z, case.delta)
            notes.append("no MILP solution: both UAS keep their plans, greedy decisions")
            status = (
                ResolutionStatus.NOT_SEPARATED
                if res.status is MilpStatus.INFEASIBLE
                else ResolutionStatus.SOLVER_FAILED
            )
        r = make_resolution(
            self.name, case, self.model, status, d, u1, u2, 0.0, 0.0, elapsed, tuple(notes)
        )
        if res.feasible and not r.separated:
            r = replace(
                r,
                status=ResolutionStatus.NOT_SEPARATED,
                notes=r.notes + ("MILP solution failed the exact check",),
            )
        return r


def _joint_resolution(name, case, model, d, jr: JointLpResult, t0, notes) -> Resolution | None:
    """Resolution from a joint LP if its trajectories pass the exact check, else None."""
    if not jr.status.has_solution:
        return None
    chk, _, _ = final_check(case, model, jr.inputs1, jr.inputs2)
    if not chk.separated:
        return None
    return make_resolution(
        name,
        case,
        model,
        ResolutionStatus.SEPARATED_JOINTLY,
        d,
        jr.inputs1,
        jr.inputs2,
        jr.slack,
        0.0,
        time.perf_counter() - t0,
        tuple(notes),
    )


class JointLpPipeline:
    """Policy decisions, then the joint LP for both UAS (``greedy-joint``)."""

    def __init__(self, name: str, policy, model: DoubleIntegrator, config: CampcConfig):
        self.name = name
        self.policy = policy
        self.model = model
        self.solvers = _JointSolvers(model, config)

    def resolve(self, case: ConflictCase) -> Resolution:
        """Decide, solve the joint LP, check exactly."""
        case = check_case_model(case, self.model)
        t0 = time.perf_counter()
        d = self.policy.decide(case)
        jr = self.solvers.get(case.n_steps).solve(case, d)
        r = _joint_resolution(self.name, case, self.model, d, jr, t0, ("joint LP",))
        if r is not None:
            return r
        if jr.status.has_solution:
            u1, u2, status = jr.inputs1, jr.inputs2, ResolutionStatus.NOT_SEPARATED
            notes = ("joint LP slack > 0",)
        else:
            u1, u2 = self.model.plan_inputs(case.x1), self.model.plan_inputs(case.x2)
            status = ResolutionStatus.SOLVER_FAILED
            notes = (f"joint LP {jr.status.value}: both UAS keep their plans",)
        return make_resolution(
            self.name,
            case,
            self.model,
            status,
            d,
            u1,
            u2,
            jr.slack,
            0.0,
            time.perf_counter() - t0,
            notes,
        )


def window_candidates(case: ConflictCase, model: DoubleIntegrator, base: np.ndarray):
    """Decision sequences holding one face over the conflict window, best first.

    The window is the set of steps that the tube boxes alone cannot prove separated
    (:func:`~l2f_deconflict.milp.prune`); outside it ``base`` is kept. Faces are ranked
    by their summed planned margin over the window; faces impossible at some window step
    are skipped.

    Returns
    -------
    list of (face, (N+1,) int array) pairs.
    """
    pr = prune(case, model)
    window = np.flatnonzero(~pr.guaranteed)
    if window.size == 0:
        return []
    margins = face_margins(case.z[window], case.delta).sum(axis=0)
    feasible = pr.possible[window].all(axis=0)
    out = []
    for f in np.argsort(-margins, kind="stable"):
        if not feasible[f]:
            continue
        d = np.array(base, dtype=np.int64)
        d[window] = f
        out.append((int(f), d))
    return out


def repair_decisions(
    case: ConflictCase,
    d: np.ndarray,
    z: np.ndarray,
    lambdas: np.ndarray,
    possible: np.ndarray,
    tol: float = 1e-9,
) -> np.ndarray:
    """One repair of ``d`` after an attempt that left slack.

    At each step with slack ``lambdas_k > tol``, the face is replaced by the face of
    largest margin of the attempt's own ``z_k`` (N+1, 3) among the faces the tube boxes
    allow (``possible``, (N+1, 6) bool) other than the current one. Where ``d`` flips
    between opposite faces of one axis, the attempt's ``z`` is pulled towards zero along
    that axis and the repair picks a perpendicular face: a bridge a trajectory can follow.
    """
    marg = face_margins(z, case.delta)
    marg = np.where(possible, marg, -np.inf)
    out = np.array(d, dtype=np.int64)
    bad = np.flatnonzero(np.asarray(lambdas) > tol)
    marg[bad, out[bad]] = -np.inf
    choice = np.argmax(marg[bad], axis=1)
    ok = np.isfinite(marg[bad, choice])
    out[bad[ok]] = choice[ok]
    return out


def bridge_candidates(case: ConflictCase, d: np.ndarray, possible, widths=(1, 2, 3)):
    """Decision sequences that bridge every flip between opposite faces of one axis.

    A flip ``d_k -> d_{k+1}`` between opposite faces (e.g. Y_NEG -> Y_POS) asks ``z`` to
    jump across the separation cube in one step. Each candidate holds, over the ``2 w``
    steps around every flip, one perpendicular face (the r-th best by summed planned
    margin among the faces possible there), for ``w`` in ``widths`` and ``r`` in 0, 1.

    Returns
    -------
    list of (label, (N+1,) int array).
    """
    d = np.asarray(d, dtype=np.int64)
    n1 = d.size
    flips = np.flatnonzero((d[:-1] // 2 == d[1:] // 2) & (d[:-1] != d[1:]))
    if flips.size == 0:
        return []
    margins = face_margins(case.z, case.delta)
    out = []
    for w in widths:
        for rank in (0, 1):
            dc = d.copy()
            for k in flips:
                lo, hi = max(0, k - w + 1), min(n1, k + w + 1)
                axis = d[k] // 2
                perp = [f for f in range(6) if f // 2 != axis and possible[lo:hi, f].all()]
                if len(perp) <= rank:
                    continue
                perp.sort(key=lambda f: -margins[lo:hi, f].sum())
                dc[lo:hi] = perp[rank]
            if not np.array_equal(dc, d):
                out.append((f"bridge w={w} r={rank}", dc))
    return out


class PlusPipeline:
    """Algorithm 1, then a cascade over repaired decisions (``greedy-plus``).

    The cascade, stopping at the first exact separation: (1) Algorithm 1 with the
    policy's decisions; (2) the same decisions again through the *attempt* solver; (3) up
    to ``max_repairs`` rounds of :func:`repair_decisions`; (4) :func:`bridge_candidates`;
    (5) :func:`window_candidates`. With ``joint=True`` an attempt is the joint LP (both
    UAS move together, ``greedy-plus``); with ``joint=False`` it is Algorithm 1's two
    sequential CA-MPCs, so the scheme stays decentralised (``greedy-plus-seq``; stage 2
    is then skipped, it would repeat stage 1).

    Parameters
    ----------
    name : str
        Pipeline name.
    policy : ConflictResolutionPolicy
        First decisions.
    model : DoubleIntegrator
        Dynamics and bounds.
    config : CampcConfig
        LP backend and tolerances.
    max_candidates : int
        Window candidates tried in stage 5 (at most 6 for the cube).
    max_repairs : int
        Repair rounds in stage 3.
    joint : bool
        Attempts by joint LP (True) or by Algorithm 1 (False).
    """

    def __init__(
        self,
        name,
        policy,
        model,
        config: CampcConfig,
        max_candidates: int = 6,
        max_repairs: int = 4,
        joint: bool = True,
    ):
        self.name = name
        self.policy = policy
        self.model = model
        self.max_candidates = int(max_candidates)
        self.max_repairs = int(max_repairs)
        self.use_joint = bool(joint)
        self.l2f = L2fPipeline(name, policy, model, config)
        self.joint = _JointSolvers(model, config)

    def _attempt(self, case, d, t0, note):
        """(Resolution if separated else None, z (N+1, 3), exact slacks (N+1,))."""
        if self.use_joint:
            jr = self.joint.get(case.n_steps).solve(case, d)
            r = _joint_resolution(self.name, case, self.model, d, jr, t0, (note,))
            if not jr.status.has_solution:
                return r, None, None
            return r, jr.states1[:, 0:3] - jr.states2[:, 0:3], jr.lambdas
        out = run_algorithm1(case, d, self.l2f.solvers)
        chk, x1, x2 = final_check(case, self.model, out.u1, out.u2)
        z = x1[:, 0:3] - x2[:, 0:3]
        faces = face_margins(z, case.delta)[np.arange(case.n_steps + 1), d]
        lam = np.maximum(0.0, -faces)
        if not chk.separated:
            return None, z, lam
        slack2 = out.campc2.slack if out.campc2 is not None else 0.0
        r = make_resolution(
            self.name,
            case,
            self.model,
            out.status,
            d,
            out.u1,
            out.u2,
            out.campc1.slack,
            slack2,
            time.perf_counter() - t0,
            out.notes + (note,),
        )
        return r, z, lam

    def resolve(self, case: ConflictCase) -> Resolution:
        """Resolve with the cascade of the class docstring."""
        case = check_case_model(case, self.model)
        t0 = time.perf_counter()
        d = self.policy.decide(case)
        out = run_algorithm1(case, d, self.l2f.solvers)
        slack2 = out.campc2.slack if out.campc2 is not None else 0.0
        chk, x1, x2 = final_check(case, self.model, out.u1, out.u2)
        if chk.separated:
            return make_resolution(
                self.name,
                case,
                self.model,
                out.status,
                d,
                out.u1,
                out.u2,
                out.campc1.slack,
                slack2,
                time.perf_counter() - t0,
                out.notes,
            )
        kind = "joint LP" if self.use_joint else "Algorithm 1"
        tried = 0
        if self.use_joint:
            tried += 1
            r, z, lam = self._attempt(case, d, t0, "Algorithm 1 failed; joint LP")
            if r is not None:
                return r
        else:
            z = x1[:, 0:3] - x2[:, 0:3]
            lam = np.maximum(0.0, -face_margins(z, case.delta)[np.arange(case.n_steps + 1), d])
        possible = prune(case, self.model).possible
        dr = d
        for i in range(self.max_repairs):
            if z is None:
                break
            nd = repair_decisions(case, dr, z, lam, possible)
            if np.array_equal(nd, dr):
                break
            dr = nd
            tried += 1
            r, z, lam = self._attempt(case, dr, t0, f"Algorithm 1 failed; {kind}, repair {i + 1}")
            if r is not None:
                return r
        cands = bridge_candidates(case, d, possible)
        cands += [(f"window face {f}", dc) for f, dc in window_candidates(case, self.model, d)][
            : self.max_candidates
        ]
        for label, dc in cands:
            tried += 1
            r, _, _ = self._attempt(case, dc, t0, f"Algorithm 1 failed; {kind}, {label}")
            if r is not None:
                return r
        return make_resolution(
            self.name,
            case,
            self.model,
            out.status,
            d,
            out.u1,
            out.u2,
            out.campc1.slack,
            slack2,
            time.perf_counter() - t0,
            out.notes + (f"no candidate separated ({tried} attempts by {kind})",),
        )
