"""Which decisions the low proposes when the policy's fail: candidate search and repair.

:class:`CandidateSearch` is the part of
:class:`~l2f_deconflict.protocol.agent.ProtocolAgent` that, with ``candidate_search``,
emulates the exchange for a few alternative decision sequences and picks the best, and,
with ``segment_separation`` alone, repairs the policy's decisions through the
``greedy-plus-seq`` cascade.
"""

from __future__ import annotations

import itertools

import numpy as np

from l2f_core.geometry import bridge_opposite_faces
from l2f_deconflict.campc import CampcStatus
from l2f_deconflict.case import ConflictCase
from l2f_deconflict.pipelines import window_candidates
from l2f_deconflict.protocol.messages import DecisionRequest

_SLACK_TOL = 1e-6
"""Slack [m] below which an emulated exchange of the candidate search counts as clean."""


class GivenDecisions:
    """The policy of the segment cascade: the decisions already obtained."""

    name = "given"

    def __init__(self) -> None:
        self.decisions: np.ndarray | None = None

    def decide(self, case: ConflictCase) -> np.ndarray:
        return np.array(self.decisions, dtype=np.int64)


class CandidateSearch:
    """Part of :class:`~l2f_deconflict.protocol.agent.ProtocolAgent`: better decisions.

    Uses the agent's ``config``, ``model``, the segment cascade (``_cascade``, ``_given``)
    and its CA-MPC solves (:class:`~l2f_deconflict.protocol.solvers.AgentSolvers`).
    """

    def _repair_for_segments(
        self, request: DecisionRequest, x_plan: np.ndarray, d: np.ndarray
    ) -> tuple[np.ndarray, str] | None:
        """(decisions, label) when CA-MPC_1 alone cannot separate with ``d`` (None: keep ``d``).

        Only with ``segment_separation``: Algorithm 1 on (own tube, the peer's look-ahead)
        runs through the ``greedy-plus-seq`` cascade (``d`` itself, repairs, bridges, one
        face over the window); its first decisions that separate between samples are
        returned, if they differ from ``d``.
        """
        if self._cascade is None:
            return None
        cfg = self.config
        case = ConflictCase(
            x_plan,
            request.high.states,
            request.low.rho,
            request.high.rho,
            cfg.resolve_delta,
            cfg.dt,
            between_samples=True,
        )
        self._given.decisions = d
        r = self._cascade.resolve(case)
        if r.separated and not np.array_equal(r.decisions, d):
            label = f"repaired for separation between samples ({r.notes[-1]})"
            return np.asarray(r.decisions, dtype=np.int64), label
        return None

    def _search_candidates(
        self,
        request: DecisionRequest,
        x_plan: np.ndarray,
        d: np.ndarray,
        res,
        others: list,
        now: float,
    ):
        """(label, decisions, CA-MPC_1 result) of the best emulated exchange.

        See :attr:`ProtocolConfig.candidate_search` and
        :attr:`ProtocolConfig.search_alone_first` (``res`` is then a screening solve).
        The candidates hold one face over the conflict window, best planned margin
        first. The pair repair of :meth:`_repair_for_segments` is not among them: as the
        first or the last candidate it separates fleets of 5-8 UAS crossing one point no
        more often (59 and 53 of 80 runs in process, against 60 without it) and costs a
        cascade of Algorithm 1 runs. Label is "" when the
        policy's own decisions ``d`` (CA-MPC_1 result ``res``) stay the best.
        """
        cfg = self.config
        high = request.high
        x_plan_high = np.hstack([high.tube_centers, high.states[:, 3:6]])
        x_plan_high[0] = high.states[0]
        if cfg.terminal_margin > 0.0:  # the peer's plan velocity at N, as its tube shows it
            x_plan_high[-1, 3:6] = (high.tube_centers[-1] - high.tube_centers[-2]) / cfg.dt
        others_high = self._others(high.uas_id, request.first_step, high.states, now)
        high_infeasible = False  # the peer's CA-MPC_2 is then infeasible for any candidate

        def score(r1, dc) -> tuple[int, float]:
            # (0 separated | 1 not | 2 no solution, slack left in total)
            nonlocal high_infeasible
            if not r1.status.has_solution:
                return 2, np.inf
            if r1.zero_slack:
                return 0, float(r1.others_slack)  # the peer keeps its trajectory
            if high_infeasible:
                return 2, np.inf
            r2 = self._solve(1, others_high, x_plan_high, r1.states, high.rho, dc, scoring=True)
            high_infeasible = r2.status is CampcStatus.INFEASIBLE
            if not r2.status.has_solution:
                return 2, np.inf
            apart = self._separation(r1.states, r2.states) >= cfg.resolve_delta
            rest = float(r1.others_slack + r2.others_slack)
            return (0, rest) if apart else (1, rest + float(r2.slack))

        def label(face: int) -> str:
            return f"window face {face}, chosen by emulated exchange"

        screened = cfg.search_alone_first
        if screened:
            entries = [("", d, res)]
            for face, dc in self._candidates(request, d):
                r1 = self._solve(-1, others, x_plan, high.states, request.low.rho, dc, True, True)
                if r1.zero_slack and r1.others_slack <= _SLACK_TOL:
                    return f"window face {face}, separates alone", dc, r1
                entries.append((label(face), dc, r1))
        else:  # lazily: solved in the ranking below, which stops once nothing can improve
            entries = itertools.chain(
                [("", d, res)], ((label(f), dc, None) for f, dc in self._candidates(request, d))
            )
        best = None
        for name, dc, r1 in entries:
            if best is not None and best[0][0] == 0 and best[0][1] <= _SLACK_TOL:
                break  # separated with no slack left anywhere: nothing to improve
            if r1 is None or (screened and r1.status.has_solution and not r1.zero_slack):
                # Not solved yet, or a screening solve: solve it as the low would fly it.
                r1 = self._solve(-1, others, x_plan, high.states, request.low.rho, dc, True)
            sc = score(r1, dc)
            if best is None or sc < best[0]:
                best = (sc, name, dc, r1)
        return best[1], best[2], best[3]

    def _candidates(self, request: DecisionRequest, d: np.ndarray):
        """(face, decisions) of the candidate search: at most ``candidate_search``, each new."""
        cfg = self.config
        tried = [d]
        for face, dc in window_candidates(request.case, self.model, d):
            if len(tried) > cfg.candidate_search:
                return
            if cfg.segment_separation:
                dc = bridge_opposite_faces(dc, request.case.z, cfg.resolve_delta)
            if any(np.array_equal(dc, t) for t in tried):
                continue
            tried.append(dc)
            yield face, dc
