"""The CA-MPC of one UAS (:class:`CampcSolver`): eq. campc as a persistent LP.

Each step owns one separation row per face with fixed coefficients; the decisions only
choose which rows get a finite bound, so the LP is built once per
``(N, model, faces, prty)`` and a solve updates bounds (:mod:`~l2f_deconflict.campc`).
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import scipy.sparse as sp

from l2f_core.geometry import SeparationFaces, segment_excursion
from l2f_core.model import DoubleIntegrator
from l2f_deconflict.campc.backends import PersistentLp
from l2f_deconflict.campc.config import CampcConfig, LpBackend
from l2f_deconflict.campc.problem import (
    check_decisions,
    check_prty,
    check_radius,
    check_states,
    clip_and_simulate,
    cube_offsets,
    dynamics_block,
    position_selector,
    state_bounds,
)
from l2f_deconflict.campc.result import CampcResult, CampcStatus
from l2f_deconflict.campc.smooth import SmoothObjective

_INF = np.inf


class CampcSolver(SmoothObjective):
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
        self.prty = check_prty(prty)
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
        self._lp = PersistentLp(
            a, c, self.config, np.arange(self._nx), np.arange(6 * n, a.shape[0])
        )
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

    def _lp_costs(self) -> np.ndarray:
        """Objective weights of the slack columns (lambda, then the others' mu)."""
        return np.concatenate([np.ones(self._nl), np.full(self._nm, self.config.others_weight)])

    def offsets(self, delta: float) -> np.ndarray:
        """(m,) offsets ``g`` used for a solve with this ``delta`` [m]."""
        if self._faces is not None:
            return self._faces.offsets
        return cube_offsets(delta)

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
        x_plan = check_states(x_plan, "x_plan", n)
        xa = np.asarray(x_avoid, dtype=float)
        if xa.ndim != 2 or xa.shape[0] != n + 1 or xa.shape[1] not in (3, 6):
            raise ValueError(
                f"x_avoid must have shape ({n + 1}, 6) or ({n + 1}, 3), got {xa.shape}"
            )
        if not np.all(np.isfinite(xa)):
            raise ValueError("x_avoid holds a non-finite value")
        p_avoid = xa[:, 0:3]
        rho = check_radius(rho)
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
        u, states = clip_and_simulate(model, x_plan[0], u)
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
