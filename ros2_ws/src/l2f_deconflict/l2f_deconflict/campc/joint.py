"""The joint LP: both UAS re-plan together for fixed decisions (the MILP, binaries fixed)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from l2f_core.geometry import SeparationFaces
from l2f_core.model import DoubleIntegrator
from l2f_deconflict.campc.backends import PersistentLp
from l2f_deconflict.campc.config import CampcConfig, LpBackend
from l2f_deconflict.campc.problem import (
    check_decisions,
    clip_and_simulate,
    cube_offsets,
    dynamics_block,
    position_selector,
    state_bounds,
)
from l2f_deconflict.campc.result import CampcStatus

_INF = np.inf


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
        self._lp = PersistentLp(a, c, self.config, cols, np.arange(12 * n, a.shape[0]))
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
        g = self._faces.offsets if self._faces is not None else cube_offsets(case.delta)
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
        u1, s1 = clip_and_simulate(self.model, case.x1[0], u1)
        u2, s2 = clip_and_simulate(self.model, case.x2[0], u2)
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
