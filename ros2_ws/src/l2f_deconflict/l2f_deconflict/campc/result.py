"""What a CA-MPC solve returns: :class:`CampcResult` and its :class:`CampcStatus`."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from l2f_deconflict.campc.config import LpBackend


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
