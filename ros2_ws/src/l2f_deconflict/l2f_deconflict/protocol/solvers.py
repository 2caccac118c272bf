"""The CA-MPCs an agent solves: one per side and further-peer capacity, built once.

A CA-MPC pays for every further-peer row block it holds, used or not (16 blocks double
the solve time of 3), so the agent builds each side's CA-MPC in a few sizes
(:data:`OTHERS_TIERS`) and a solve takes the smallest that fits.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from l2f_deconflict.campc import CampcResult, CampcSolver
from l2f_deconflict.case import ConflictCase

OTHERS_ROUNDS = 3
"""Most solves of one CA-MPC under ``others_rule`` "violated"."""

OTHERS_TIERS = (3, 8, 16, 32, 64)
"""Further-peer capacities of the CA-MPCs an agent builds: those below ``avoid_others``,
and ``avoid_others`` itself."""


class AgentSolvers:
    """Part of :class:`~l2f_deconflict.protocol.agent.ProtocolAgent`: its CA-MPC solves.

    Uses the agent's ``config``, ``model``, ``stats``, ``intended`` and the solver state
    that :class:`~l2f_deconflict.protocol.agent.ProtocolAgent` builds (``_solvers``,
    ``_others_tiers``, ``_campc_config``, ``_scoring_config``, ``_cascade``, ``_given``).
    """

    def warm_up(self) -> None:
        """Solve every CA-MPC once on a dummy conflict-free problem.

        The first solve of a persistent LP pays for building the solver's model (tens of
        ms); done at start-up it is not paid by the first exchange's latency.
        """
        n = self.config.horizon
        hover = np.zeros((n + 1, 6))
        far = hover + np.array([10.0, 0, 0, 0, 0, 0])
        d = np.zeros(n + 1, dtype=np.int64)
        scoring = (False, True) if self._scoring_config is not None else (False,)
        for prty in (-1, 1):
            for size in self._others_tiers:
                for lp in scoring:
                    self._solver(prty, size, lp).solve(
                        hover, far, 0.1, d, self.config.resolve_delta
                    )
        if self._cascade is not None:
            self._given.decisions = d
            self._cascade.resolve(
                ConflictCase(hover, far, 0.1, 0.1, self.config.resolve_delta, self.config.dt)
            )

    def _solve(
        self, priority, others, x_plan, x_avoid, rho, d, scoring=False, screen=False
    ) -> CampcResult:
        """The CA-MPC of one side (:meth:`_solver`) against ``x_avoid`` with decisions ``d``.

        ``others`` (from :meth:`_others`): the further peers it keeps apart from with
        ``others_rule`` "nearest"; with "violated" the pool it adds them from, those its
        revision comes within ``resolve_delta`` of, round after round. Its LP solves are
        counted in ``stats["lp_solves"]``, the peers added in ``stats["others_added"]``.
        ``screen``: as :meth:`CampcSolver.solve`.
        """
        cfg = self.config
        if cfg.others_rule == "nearest":
            return self._solve_once(priority, others, x_plan, x_avoid, rho, d, scoring, screen)
        active: list = []
        for _ in range(OTHERS_ROUNDS):
            res = self._solve_once(priority, active, x_plan, x_avoid, rho, d, scoring, screen)
            if not res.status.has_solution or len(active) >= cfg.avoid_others:
                break
            pool = [o for o in others if not any(o is a for a in active)]
            met = self._meets(res.states, [o[0] for o in pool], cfg.resolve_delta)
            hit = [o for o, m in zip(pool, met, strict=True) if m >= 0]
            if not hit:
                break
            self.stats.counts["others_added"] += len(hit)
            active = (active + hit)[: cfg.avoid_others]
        return res

    def _solve_once(
        self, priority, others, x_plan, x_avoid, rho, d, scoring, screen=False
    ) -> CampcResult:
        res = self._solver(priority, len(others), scoring).solve(
            x_plan, x_avoid, rho, d, self.config.resolve_delta, others, screen
        )
        self.stats.counts["lp_solves"] += res.lp_solves
        return res

    def _solver(self, priority: int, n_others: int, scoring: bool = False) -> CampcSolver:
        """The CA-MPC of one side (-1 low, +1 high) with room for ``n_others`` peers.

        The further peers' slacks weigh ``others_weight_low`` / ``_high`` by side.
        ``scoring``: the one the candidate search scores with
        (:attr:`ProtocolConfig.candidate_scoring`).
        """
        cfg = self.config
        size = next(t for t in self._others_tiers if t >= n_others)
        lp = scoring and self._scoring_config is not None
        solver = self._solvers.get((priority, size, lp))
        if solver is None:
            cc = self._scoring_config if lp else self._campc_config
            weight = cfg.others_weight_low if priority < 0 else cfg.others_weight_high
            cc = replace(cc, others_weight=float(weight))
            solver = CampcSolver(self.model, cfg.horizon, priority, config=cc, n_others=size)
            self._solvers[(priority, size, lp)] = solver
        return solver

    def _end_at_plan_velocity(self, x_plan: np.ndarray, k_a: int) -> None:
        """With ``terminal_margin``, put the plan's velocity at the window's last step.

        Into ``x_plan[-1, 3:6]``: the CA-MPC ends near it (the other rows hold the
        intended trajectory's velocities, which the CA-MPC does not constrain).
        """
        if self.config.terminal_margin > 0.0:
            k_end = np.array([k_a + x_plan.shape[0] - 1])
            x_plan[-1, 3:6] = self.intended.plan.at_steps(k_end)[0, 3:6]

    def _unsmoothed(self, res) -> str:
        """The events' note when a smooth CA-MPC returned the faithful LP's point, else "".

        That point's bang-bang inputs are what the vehicle tracks worst.
        """
        if self._campc_config.has_input_objective and res.status.has_solution and not res.smoothed:
            self.stats.counts["campc_unsmoothed"] += 1
            return ", unsmoothed"
        return ""
