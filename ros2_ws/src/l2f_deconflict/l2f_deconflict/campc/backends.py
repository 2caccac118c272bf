"""The LP backends behind every CA-MPC: HiGHS (dual simplex) and OSQP (ADMM), persistent.

A :class:`PersistentLp` holds one LP whose matrix and costs never change; each solve
passes new bounds only, so the solver keeps its factorisation and warm start.
"""

from __future__ import annotations

import highspy
import numpy as np
import osqp
import scipy.sparse as sp

from l2f_deconflict.campc.config import CampcConfig, LpBackend
from l2f_deconflict.campc.result import CampcStatus

_INF = np.inf


class PersistentLp:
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
