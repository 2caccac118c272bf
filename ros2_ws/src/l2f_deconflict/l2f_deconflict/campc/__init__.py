"""Collision-avoidance MPC (eq. campc of the paper) as a persistent linear program.

One UAS ``j`` with planned states ``x_j`` re-plans its inputs to stay in its robustness
tube while keeping, at every step ``k``, the face ``d_k`` chosen by conflict resolution
between itself and a trajectory ``x_avoid`` it must avoid::

    min  sum_k lambda_k
    s.t. x'_0 = x_j,0,  x'_{k+1} = A x'_k + B u'_k             k = 0..N-1
         |C x'_k - C x_j,k|_inf <= rho                           k = 0..N
         prty * H^{d_k} C (x_avoid,k - x'_k) <= g^{d_k} + lambda_k,  lambda_k >= 0
         |u'_k| <= u_max, |v'_k| <= v_max                        (per axis)

Formulation: states are kept as variables (sparse, banded dynamics rows) rather than
condensed into affine functions of u, which is faster: on 180 generated conflicts with
greedy decisions, HiGHS warm solves take 1.22 ms p50 sparse against 1.84 ms condensed
(the condensed rows are dense: 10 K non-zeros for 161 columns), and OSQP converges no
better condensed (8 of 12 hard LPs still at the iteration limit).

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
term; its polish step fails on these degenerate LPs. Where OSQP returns no
solution, or one that fails the re-simulation check, the solve falls back to HiGHS
(``CampcConfig.osqp_fallback``) and the result's ``backend`` says so.

Exactness. The separation rows are tightened by ``sep_margin`` (10 um) and the tube and
velocity bounds by ``feas_margin`` (1 um), so that a zero-slack LP solution still meets
``>= delta`` and the tube after round-off (ADMM residuals integrate over the horizon).
The solver's inputs are clipped to ``u_max`` and re-simulated through
:meth:`DoubleIntegrator.simulate`; the reported slacks ``lambdas`` are recomputed
exactly from that re-simulated trajectory against the true ``g`` (no margin), so "zero
slack" is a statement about the trajectory the UAS would fly, not about a solver iterate.

Input objective (an improvement beside the paper, off by default). The paper's LP has no
cost on the inputs, so the simplex returns a vertex whose accelerations jump between
``+-u_max`` from one step to the next (a largest step of 11.8 m/s^2 on every generated
case of ``benchmarks/bench_campc_smooth.py``), which a real attitude controller cannot
follow. With ``CampcConfig.input_weight`` ``w_u`` (and optionally ``input_rate_weight``
``w_du``) the solver returns, among the solutions of least slack, one minimising ``w_u
sum_k |u_k - u_plan,k|_1 + w_du sum_k |u_{k+1} - u_k|_1``, with ``u_plan =
model.plan_inputs(x_plan)``; still LPs, on a second persistent model. The slack optimum
is kept exactly (within ``lex_tol``), not by trusting the weights to be small: a
weighted solve is accepted only when its exact slack is zero or its LP slack matches the
faithful LP's optimum, else the lexicographic pair (faithful LP, then the input terms
under ``sum lambda <= optimum + lex_tol / 2``) is solved. (The exact slack of LP-optimal
points is not unique, for the faithful LP too: it can differ by up to the row
tightening, ``sep_margin`` plus the segment margin, per step with slack; a smooth point
keeps the faithful one's zero slack against ``x_avoid``.) See :class:`SmoothMethod` and
``benchmarks/bench_campc_smooth.py``: on 300 generated conflicts with greedy decisions,
weighted-then-verified needs 1.16 LP solves per call, 1.6-2.0 ms p50 against 1.5-1.6 ms
for the faithful LP; always lexicographic ~6 ms; the rate term ~7 ms (10x the simplex
iterations). The OSQP backend works but is not reasonable here: ADMM reaches its
iteration limit on most of these LPs and the HiGHS fallback answers (~130 ms p50).

The joint LP (:class:`JointLpSolver`, an improvement beside the paper) is the MILP with
its binaries fixed to ``d``: both UAS move at once, ``H^{d_k} C (x'_1,k - x'_2,k) <= g +
lambda_k``. Given decisions for which the MILP is feasible, it has a zero-slack solution
by construction.

Where each part lives
    ``config.py``
        :class:`CampcConfig` (backend, tolerances, the extensions beside the paper),
        :class:`LpBackend`, :class:`SmoothMethod` and the presets' weights.
    ``result.py``
        :class:`CampcResult` and :class:`CampcStatus`.
    ``problem.py``
        The LP's pieces: input checks, dynamics rows, face selectors, state bounds.
    ``backends.py``
        The persistent HiGHS / OSQP LP behind every solve.
    ``solver.py``
        :class:`CampcSolver`, CA-MPC_j for one UAS.
    ``smooth.py``
        Its input objective (the smoothest of the slack-optimal inputs).
    ``joint.py``
        :class:`JointLpSolver` and :class:`JointLpResult`.
"""

from l2f_deconflict.campc.config import (
    OTHERS_WEIGHT,
    SMOOTH_INPUT_WEIGHT,
    SMOOTH_RATE_PRESET_WEIGHT,
    SMOOTH_RATE_WEIGHT,
    CampcConfig,
    LpBackend,
    SmoothMethod,
)
from l2f_deconflict.campc.joint import JointLpResult, JointLpSolver
from l2f_deconflict.campc.problem import (
    check_decisions,
    dynamics_block,
    position_selector,
    state_bounds,
)
from l2f_deconflict.campc.result import CampcResult, CampcStatus
from l2f_deconflict.campc.solver import CampcSolver

__all__ = [
    "OTHERS_WEIGHT",
    "SMOOTH_INPUT_WEIGHT",
    "SMOOTH_RATE_PRESET_WEIGHT",
    "SMOOTH_RATE_WEIGHT",
    "CampcConfig",
    "CampcResult",
    "CampcSolver",
    "CampcStatus",
    "JointLpResult",
    "JointLpSolver",
    "LpBackend",
    "SmoothMethod",
    "check_decisions",
    "dynamics_block",
    "position_selector",
    "state_bounds",
]
