"""The lower-priority side of an exchange (Algorithm 1, steps 2 and 4).

:class:`LowSide` is the part of :class:`~l2f_deconflict.protocol.agent.ProtocolAgent`
that solves CA-MPC_1 for the conflict it resolves, sends the proposal (or adopts alone),
and adopts its revision when the outcome comes or ``apply_at`` does.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from l2f_core.geometry import bridge_opposite_faces
from l2f_deconflict.campc import CampcStatus, check_decisions
from l2f_deconflict.protocol.messages import (
    Actions,
    Adoption,
    DecisionRequest,
    EventCode,
    Level,
    LookAheadData,
    Outcome,
    OutcomeCode,
    Proposal,
    ProtocolEvent,
    Source,
    exchange_id,
)


@dataclass
class PendingExchange:
    """An exchange this UAS started as the low, awaiting the high's outcome.

    Attributes
    ----------
    exchange_id, peer : int
        The exchange and the high.
    k_a : int
        Grid index of ``apply_at``.
    apply_at : float
        When both switch to their revisions [s].
    states, theirs : (N+1, 6) arrays
        This UAS' CA-MPC_1 revision and the high's states it was solved against [m, m/s].
    tube : (N+1, 3) array
        This UAS' mission plan on the window [m].
    slack : float
        CA-MPC_1's slack [m].
    sent_at, received_at : float
        When the proposal went out and the peer look-ahead that showed the conflict
        arrived [s].
    proposal : Proposal or None
        The proposal, sent again with ``repeat_proposal``.
    """

    exchange_id: int
    peer: int
    k_a: int
    apply_at: float
    states: np.ndarray
    theirs: np.ndarray
    tube: np.ndarray
    slack: float
    sent_at: float
    received_at: float
    proposal: Proposal | None = None


class LowSide:
    """Part of :class:`~l2f_deconflict.protocol.agent.ProtocolAgent`: the low's steps.

    Uses the agent's ``config``, ``intended``, ``stats``, ``adoptions``, ``_pending``,
    ``_blocked``, ``_unanswered``, ``_failed_at`` and its exchange counter.
    """

    def begin_exchange(
        self,
        request: DecisionRequest,
        decisions: np.ndarray | None,
        policy: str,
        now: float,
        why_fallback: str = "",
    ) -> Actions:
        """Steps 2-3 on the low side: CA-MPC_1 and the proposal.

        Parameters
        ----------
        request : DecisionRequest
            From :meth:`conflict_request` of the same cycle.
        decisions : (N+1,) int array or None
            The service's answer; None (or invalid) uses the local fallback policy.
        policy : str
            Name of the policy that answered.
        now : float
            Current time [s].
        why_fallback : str
            Why the service gave no usable answer (for the event).
        """
        cfg = self.config
        events = [
            ProtocolEvent(
                EventCode.CONFLICT_DETECTED,
                Level.INFO,
                request.peer,
                f"first conflict step {request.first_conflict} of window at "
                f"{request.first_step * cfg.dt:.3f} s",
                request.min_gap,
            )
        ]
        d = None
        if decisions is not None:
            try:
                d = check_decisions(np.asarray(decisions), cfg.horizon)
            except ValueError as exc:
                why_fallback = f"invalid decisions from the service: {exc}"
        if d is None:
            t = time.perf_counter()
            d = np.asarray(self._fallback.decide(request.case), dtype=np.int64)
            policy = self._fallback.name
            events.append(
                ProtocolEvent(
                    EventCode.FALLBACK_POLICY,
                    Level.WARN,
                    request.peer,
                    f"{why_fallback or 'no decisions'}; local {policy} used",
                    time.perf_counter() - t,
                )
            )
        else:
            events.append(
                ProtocolEvent(
                    EventCode.DECISIONS,
                    Level.INFO,
                    request.peer,
                    f"policy={policy} decisions={','.join(str(int(v)) for v in d)}",
                )
            )
        if cfg.segment_separation:
            d = bridge_opposite_faces(d, request.case.z, cfg.resolve_delta)
        tube = request.low.tube_centers
        x_plan = np.hstack([tube, request.low.states[:, 3:6]])
        x_plan[0] = request.low.states[0]
        self._end_at_plan_velocity(x_plan, request.first_step)
        others = self._others(request.peer, request.first_step, request.low.states, now)
        # With candidate_scoring "lp" every emulated solve is the LP's, and the flown
        # CA-MPC solves only what is proposed (below).
        scoring = cfg.candidate_search > 0 and self._scoring_config is not None
        screen = cfg.candidate_search > 0 and cfg.search_alone_first  # solved again if kept
        high, rho = request.high.states, request.low.rho
        res = self._solve(-1, others, x_plan, high, rho, d, scoring, screen)
        # Infeasible is the tube's verdict (start state, tube, bounds): every separation
        # and further-peer row has its slack, so no other decisions can make it feasible.
        # A revision clear of its pair but not of a further peer would bring the next
        # conflict with it (and be adopted alone): other candidates may be clear of both.
        if res.status is not CampcStatus.INFEASIBLE and (
            not res.zero_slack
            or (cfg.candidate_search > 0 and self._meets_further(res.states, others))
        ):
            t = time.perf_counter()
            if cfg.candidate_search > 0:
                label, d2, res2 = self._search_candidates(request, x_plan, d, res, others, now)
            else:
                label, d2, res2 = "", d, res
                repaired = self._repair_for_segments(request, x_plan, d)
                if repaired is not None:
                    d2, label = repaired
                    res2 = self._solve(-1, others, x_plan, high, rho, d2)
            d, res = d2, res2
            if label:
                events.append(
                    ProtocolEvent(
                        EventCode.DECISIONS,
                        Level.INFO,
                        request.peer,
                        f"{label}: decisions={','.join(str(int(v)) for v in d)}",
                        time.perf_counter() - t,
                    )
                )
        if scoring and res.status.has_solution:
            res = self._solve(-1, others, x_plan, high, rho, d)
        if not res.status.has_solution:
            self._failed_at = request.first_step
            events.append(
                ProtocolEvent(
                    EventCode.CAMPC_FAILED,
                    Level.WARN,
                    request.peer,
                    f"CA-MPC_1 {res.status.value}: keeping the intended trajectory",
                    res.slack,
                )
            )
            return self._events(*events)
        self._counter += 1
        xid = exchange_id(self._epoch, self._counter)
        if request.alone:
            return self._adopt_unanswered(request, xid, res, now, events)
        t_a = request.first_step * cfg.dt
        revised = LookAheadData(
            self.uas_id,
            int(cfg.priority),
            self._sequence,
            Source.REVISED,
            t_a,
            cfg.dt,
            self.intended.plan.rho,
            cfg.validity_s,
            res.states,
            tube,
        )
        prop = Proposal(
            self.uas_id,
            request.peer,
            xid,
            self._sequence,
            request.high.sequence,
            t_a,
            d,
            policy,
            float(res.slack),
            not res.zero_slack,
            revised,
        )
        if cfg.adopt_when_clear and res.zero_slack:
            return self._adopt_alone(request, replace(prop, adopted=True), tube, events)
        self._pending = PendingExchange(
            xid,
            request.peer,
            request.first_step,
            t_a,
            res.states,
            request.high.states,
            tube,
            float(res.slack),
            now,
            request.lookahead_received_at,
            prop,
        )
        events.append(
            ProtocolEvent(
                EventCode.PROPOSAL_SENT,
                Level.INFO,
                request.peer,
                f"exchange {xid:#x} apply_at {t_a:.3f} s slack {res.slack:.4g} m "
                f"({res.status.value}, {res.solve_time_s * 1e3:.2f} ms"
                f"{self._unsmoothed(res)})",
                float(res.slack),
            )
        )
        return Actions(proposals=(prop,)) + self._events(*events)

    def _adopt_alone(self, request, notice: Proposal, tube, events: list) -> Actions:
        """:attr:`ProtocolConfig.adopt_when_clear`: adopt CA-MPC_1's zero-slack revision.

        The ``notice`` (the proposal, ``adopted``) still goes to the high: the paper's step
        2 sends UAS 1's new trajectory to UAS 2 (its Algorithm 1 skips that when UAS 1
        alone separates); the high answers nothing.
        """
        xid, states = notice.exchange_id, notice.revised.states
        k_a = request.first_step
        self._blocked[request.peer] = k_a * self.config.dt
        self._adopt(k_a, states)
        theirs = request.high.states
        sep = self._separation(states, theirs)
        adoption = Adoption(
            xid, request.peer, "low", OutcomeCode.KEPT_PLAN, k_a, states, theirs, tube, sep
        )
        self.adoptions.append(adoption)
        self.stats.counts["adopted_when_clear"] += 1
        events.append(
            ProtocolEvent(
                EventCode.RESOLVED,
                Level.INFO,
                request.peer,
                f"exchange {xid:#x} as low: separated alone by CA-MPC_1 (zero slack), adopted "
                f"at {k_a * self.config.dt:.3f} s without waiting for an answer",
                sep,
            )
        )
        return Actions(proposals=(notice,), adoptions=(adoption,)) + self._events(*events)

    def _adopt_unanswered(self, request, xid: int, res, now: float, events: list) -> Actions:
        """``high_acts_after_s``: adopt the CA-MPC_1 revision of an unanswered conflict."""
        k_a, peer = request.first_step, request.peer
        since = self._unanswered.pop(peer, now)
        self._blocked[peer] = k_a * self.config.dt
        self._adopt(k_a, res.states)
        theirs = request.high.states
        sep = self._separation(res.states, theirs)
        code = OutcomeCode.REVISED if res.zero_slack else OutcomeCode.FAILED
        tube = request.low.tube_centers
        adoption = Adoption(xid, peer, "high", code, k_a, res.states, theirs, tube, sep)
        self.adoptions.append(adoption)
        events.append(
            ProtocolEvent(
                EventCode.UNANSWERED_CONFLICT,
                Level.WARN,
                peer,
                f"conflict with lower-priority uas {peer} unanswered for {now - since:.2f} s: "
                f"resolved alone from {k_a * self.config.dt:.3f} s (slack {res.slack:.4g} m, "
                f"min separation {sep:.4f} m)",
                sep,
            )
        )
        return Actions(adoptions=(adoption,)) + self._events(*events)

    # --- low side, end -----------------------------------------------------------------
    def on_outcome(self, o: Outcome, now: float) -> Actions:
        """Step 4 on the low side: adopt at ``apply_at`` if the outcome is the awaited one."""
        if o.to_uas != self.uas_id:
            self.stats.counts["outcome_misaddressed"] += 1
            return Actions()
        key = (o.from_uas, o.exchange_id)
        if key in self._seen_set:
            self.stats.counts["outcome_duplicate"] += 1
            return self._events(
                ProtocolEvent(
                    EventCode.DUPLICATE,
                    Level.WARN,
                    o.from_uas,
                    f"outcome {o.exchange_id:#x} already handled",
                )
            )
        p = self._pending
        if p is None or p.exchange_id != o.exchange_id or p.peer != o.from_uas:
            self.stats.counts["outcome_stale"] += 1
            self._remember(key)
            return self._events(
                ProtocolEvent(
                    EventCode.STALE,
                    Level.WARN,
                    o.from_uas,
                    f"outcome {o.exchange_id:#x} matches no pending exchange",
                )
            )
        self._remember(key)
        if now >= p.apply_at - 1e-9:
            # Too late to switch together: the low resolves alone (the high, if it
            # revised, did so against the very revision the low now adopts).
            self.stats.counts["outcome_late"] += 1
            return self._resolve_alone(now) + self._events(
                ProtocolEvent(
                    EventCode.LATE_OUTCOME,
                    Level.WARN,
                    o.from_uas,
                    f"outcome {o.exchange_id:#x} arrived {now - p.apply_at:.3f} s after apply_at",
                )
            )
        code = OutcomeCode(o.outcome)
        if code is OutcomeCode.REJECTED:
            self._pending = None
            if o.revised is not None and o.revised.uas_id == o.from_uas:
                self.on_lookahead(o.revised, now)  # the peer's newest: retry on it
            return self._events(
                ProtocolEvent(
                    EventCode.EXCHANGE_REJECTED,
                    Level.WARN,
                    o.from_uas,
                    f"exchange {o.exchange_id:#x} rejected by the peer; retrying later",
                )
            )
        n1 = self.config.horizon + 1
        if o.revised is None or o.revised.states.shape != (n1, 6):
            theirs = p.theirs
        else:
            theirs = o.revised.states
        self._pending = None
        self._blocked[p.peer] = p.apply_at
        self._adopt(p.k_a, p.states)
        sep = self._separation(p.states, theirs)
        adoption = Adoption(
            p.exchange_id, p.peer, "low", code, p.k_a, p.states, theirs, p.tube, sep
        )
        self.adoptions.append(adoption)
        ok = code is not OutcomeCode.FAILED and sep >= self.config.resolve_delta
        ev = ProtocolEvent(
            EventCode.RESOLVED if ok else EventCode.RESOLUTION_FAILED,
            Level.INFO if ok else Level.WARN,
            p.peer,
            f"exchange {p.exchange_id:#x} as low: {code.name}, adopted at "
            f"{p.apply_at:.3f} s, latency_s={now - p.sent_at:.4f} "
            f"from_lookahead_s={now - p.received_at:.4f}",
            sep,
        )
        return Actions(adoptions=(adoption,)) + self._events(ev)

    def _resolve_alone(self, now: float) -> Actions:
        p = self._pending
        self._pending = None
        self._blocked[p.peer] = p.apply_at
        self._adopt(p.k_a, p.states)
        sep = self._separation(p.states, p.theirs)
        adoption = Adoption(
            p.exchange_id,
            p.peer,
            "low",
            OutcomeCode.FAILED,
            p.k_a,
            p.states,
            p.theirs,
            p.tube,
            sep,
            timed_out=True,
        )
        self.adoptions.append(adoption)
        ev = ProtocolEvent(
            EventCode.EXCHANGE_TIMEOUT,
            Level.WARN,
            p.peer,
            f"exchange {p.exchange_id:#x}: no outcome by apply_at {p.apply_at:.3f} s; "
            f"resolved alone against the peer's last look-ahead (slack {p.slack:.4g} m, "
            f"min separation {sep:.4f} m)",
            sep,
        )
        return Actions(adoptions=(adoption,)) + self._events(ev)
