"""The input objective of the CA-MPC: the smoothest inputs among the slack-optimal ones.

:class:`SmoothObjective` is the part of :class:`~l2f_deconflict.campc.solver.CampcSolver`
that builds the second, weighted LP and solves it so that the paper's slack optimum is
kept exactly (:class:`~l2f_deconflict.campc.config.SmoothMethod`; measured in
``benchmarks/bench_campc_smooth.py``).
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import scipy.sparse as sp

from l2f_deconflict.campc.backends import PersistentLp
from l2f_deconflict.campc.config import LpBackend, SmoothMethod
from l2f_deconflict.campc.result import CampcResult, CampcStatus

_INF = np.inf


def _slack_optimal(res: CampcResult, faithful: CampcResult, tol: float) -> bool:
    """Whether ``res`` is as slack-optimal as the faithful LP's ``faithful`` answer.

    Its LP slack (the objective the LP proves optimal) within ``tol``, and zero exact
    slack against ``x_avoid`` wherever the faithful answer has it. The exact slacks of
    LP-optimal points are not unique: the rows are tightened by ``sep_margin`` and the
    segment margin (15 mm at 5.9 m/s^2 and 0.1 s), and the exact slack can differ by up to
    that per step with slack. Asking also for the vertex's exact total would refuse
    smooth points over a few mm and fly the vertex's bang-bang inputs, which the vehicle
    tracks 0.25-0.38 m off in the 4-UAS case study.
    """
    return res.lp_objective <= faithful.lp_objective + tol and (
        res.zero_slack or not faithful.zero_slack
    )


def _total_slack(res: CampcResult) -> float:
    """Exact slack against ``x_avoid`` and the others together, what the LP minimises.

    The smooth LP may move slack between them without changing the sum, which is allowed.
    """
    return res.slack + res.others_slack


class SmoothObjective:
    """Part of :class:`~l2f_deconflict.campc.solver.CampcSolver`: the input objective.

    Uses the solver's ``config``, ``model``, ``n_steps``, its column layout (``_nx``,
    ``_nu``, ``_nl``, ``_nm``, ``_row_lo``) and :meth:`_solve_lp`, :meth:`_lp_costs`.
    """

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
        self._lp_w = PersistentLp(aw, cw, cfg, np.arange(self._nx), np.arange(6 * n, aw.shape[0]))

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
