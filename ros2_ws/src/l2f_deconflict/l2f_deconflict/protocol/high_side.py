"""The higher-priority side of an exchange (Algorithm 1, step 3).

:class:`HighSide` is the part of :class:`~l2f_deconflict.protocol.agent.ProtocolAgent`
that validates a low's proposal, keeps its trajectory or solves CA-MPC_2 against the
low's revision, adopts, and answers with an outcome.
"""

from __future__ import annotations

import numpy as np

from l2f_deconflict.campc import check_decisions
from l2f_deconflict.lookahead import yields_to
from l2f_deconflict.protocol.grid import grid_index, on_grid
from l2f_deconflict.protocol.messages import (
    Actions,
    Adoption,
    EventCode,
    Level,
    LookAheadData,
    Outcome,
    OutcomeCode,
    Proposal,
    ProtocolEvent,
    Source,
)
from l2f_deconflict.protocol.peers import PeerView, peer_window

_ANSWERS_KEPT = 256
"""Outcomes a high keeps to answer repeated proposals again (``repeat_proposal``)."""


class HighSide:
    """Part of :class:`~l2f_deconflict.protocol.agent.ProtocolAgent`: the high's step.

    Uses the agent's ``config``, ``intended``, ``stats``, ``adoptions``, ``_peers``,
    ``_pending``, ``_unanswered``, ``_answers`` and the ids it has handled.
    """

    def _reject(
        self,
        p: Proposal,
        why: str,
        code: EventCode = EventCode.STALE,
        current: LookAheadData | None = None,
    ) -> Actions:
        """REJECTED outcome; ``current``: this UAS' newest look-ahead, for the retry.

        A rejection revises no trajectory, so its ``min_separation`` is inf (no pair of
        outcome trajectories to measure), a value every receiver accepts; NaN is refused
        as malformed (:func:`~l2f_deconflict.nodes.conversions.msg_to_outcome`).
        """
        out = Outcome(
            self.uas_id,
            p.from_uas,
            p.exchange_id,
            p.apply_at,
            OutcomeCode.REJECTED,
            0.0,
            float("inf"),
            current,
        )
        ev = ProtocolEvent(
            code, Level.WARN, p.from_uas, f"proposal {p.exchange_id:#x} rejected: {why}"
        )
        return Actions(outcomes=(out,)) + self._events(ev)

    def on_proposal(self, p: Proposal, now: float) -> Actions:
        """Step 3 on the high side: validate, solve CA-MPC_2 if needed, answer.

        A repeated proposal gets the outcome it had before, while ``apply_at`` is ahead.
        """
        if p.from_uas == self.uas_id:
            return Actions()
        if p.to_uas != self.uas_id:
            self.stats.counts["proposal_misaddressed"] += 1
            return Actions()
        self._unanswered.pop(p.from_uas, None)  # the low is on it
        key = (p.from_uas, p.exchange_id)
        if key in self._seen_set:
            self.stats.counts["proposal_duplicate"] += 1
            answer = self._answers.get(key)
            if answer is None or now >= p.apply_at - 1e-9:
                return self._events(
                    ProtocolEvent(
                        EventCode.DUPLICATE,
                        Level.WARN,
                        p.from_uas,
                        f"proposal {p.exchange_id:#x} already handled",
                    )
                )
            # A repeat (repeat_proposal): the outcome may have been lost; the same again.
            return Actions(outcomes=(answer,)) + self._events(
                ProtocolEvent(
                    EventCode.REPEAT_ANSWERED,
                    Level.INFO,
                    p.from_uas,
                    f"proposal {p.exchange_id:#x} repeated: answered again "
                    f"({OutcomeCode(answer.outcome).name})",
                )
            )
        self._remember(key)
        acts = self._answer(p, now)
        for o in acts.outcomes:
            self._answers[key] = o
            if len(self._answers) > _ANSWERS_KEPT:
                self._answers.popitem(last=False)
        return acts

    def _answer(self, p: Proposal, now: float) -> Actions:
        """:meth:`on_proposal` for a proposal not handled before."""
        cfg = self.config
        if p.adopted:
            return self._note_adoption(p, now)
        if self.intended is None:
            return self._reject(p, "no mission plan yet")
        if not yields_to(p.revised.priority, p.from_uas, cfg.priority, self.uas_id):
            return self._reject(p, f"sender priority {p.revised.priority} does not yield")
        k_a = on_grid(p.apply_at, cfg.dt)
        if k_a is None or abs(p.revised.t0 - p.apply_at) > 1e-6:
            return self._reject(
                p, f"apply_at {p.apply_at!r} is not a step boundary", EventCode.BAD_INPUT
            )
        if p.apply_at - now > cfg.horizon * cfg.dt:
            # A low proposes for its next steps; adopting further ahead would also extend
            # the intended trajectory to that step (a year's steps do not fit in memory).
            return self._reject(
                p,
                f"apply_at {p.apply_at:.3f} s is more than the horizon "
                f"({cfg.horizon * cfg.dt:.3f} s) after the time of reception ({now:.3f} s)",
                EventCode.BAD_INPUT,
            )
        n1 = cfg.horizon + 1
        if p.revised.states.shape != (n1, 6) or np.asarray(p.decisions).shape != (n1,):
            return self._reject(
                p,
                f"shapes {p.revised.states.shape}, {np.asarray(p.decisions).shape}",
                EventCode.BAD_INPUT,
            )
        try:
            d = check_decisions(np.asarray(p.decisions), cfg.horizon)
        except ValueError as exc:
            return self._reject(p, str(exc), EventCode.BAD_INPUT)
        if now >= p.apply_at - 1e-9:
            self.stats.counts["proposal_late"] += 1
            if cfg.follow_late_proposal and self._pending is None:
                return self._follow_late(p, d, k_a, now)
            return self._reject(p, f"apply_at {p.apply_at:.3f} s already passed ({now:.3f} s)")
        if p.to_lookahead_sequence < self._changed_since_seq:
            # Its CA-MPC_1 aimed at a trajectory this UAS has since left: the low retries
            # at once on the current look-ahead, sent along. (Adopting such a revision
            # where it still clears the current trajectory separates the 16-UAS circle
            # swap in process, paper LP, in 3 of 10 seeds against 6.)
            self.stats.counts["proposal_stale"] += 1
            return self._reject(
                p,
                f"built on look-ahead {p.to_lookahead_sequence}, trajectory changed at "
                f"{self._changed_since_seq}",
                current=self.lookahead(now),
            )
        if self._pending is not None:
            self.stats.counts["proposal_busy"] += 1
            return self._reject(
                p,
                f"busy with exchange {self._pending.exchange_id:#x}",
                EventCode.EXCHANGE_REJECTED,
            )
        x1 = p.revised.states
        code, mine, slack, sep, unsmoothed = self._campc2(p, k_a, x1, d, now)
        tube = self.intended.plan.at_steps(np.arange(k_a, k_a + n1))[:, 0:3]
        revised = LookAheadData(
            self.uas_id,
            int(cfg.priority),
            self._sequence,
            Source.PLAN if code is OutcomeCode.KEPT_PLAN else Source.REVISED,
            p.apply_at,
            cfg.dt,
            self.intended.plan.rho,
            cfg.validity_s,
            mine,
            tube,
        )
        out = Outcome(
            self.uas_id, p.from_uas, p.exchange_id, p.apply_at, code, slack, sep, revised
        )
        adoption = Adoption(p.exchange_id, p.from_uas, "high", code, k_a, mine, x1, tube, sep)
        self.adoptions.append(adoption)
        ok = code is not OutcomeCode.FAILED
        ev = ProtocolEvent(
            EventCode.RESOLVED if ok else EventCode.RESOLUTION_FAILED,
            Level.INFO if ok else Level.WARN,
            p.from_uas,
            f"exchange {p.exchange_id:#x} as high: {code.name} (slack {slack:.4g} m{unsmoothed})",
            sep,
        )
        return Actions(outcomes=(out,), adoptions=(adoption,)) + self._events(ev)

    def _follow_late(self, p: Proposal, d: np.ndarray, k_a: int, now: float) -> Actions:
        """``follow_late_proposal``: revise against a proposal that came after ``apply_at``.

        Its low has by now resolved alone (``exchange_timeout``): it flies the proposed
        revision from ``apply_at``. So this UAS solves CA-MPC_2 against that revision from
        its own next step boundary, as it would have in time, and adopts the answer;
        nothing is sent (the low no longer waits for an outcome).
        """
        cfg = self.config
        n1 = cfg.horizon + 1
        k = grid_index(now, cfg.dt) + 1
        ks = np.arange(k, k + n1)
        x1 = peer_window(p.revised, k, n1, cfg.dt)  # past its end: at constant velocity
        shifted = d[np.minimum(np.arange(k - k_a, k - k_a + n1), cfg.horizon)]
        code, mine, slack, sep, _ = self._campc2(p, k, x1, shifted, now)
        tube = self.intended.plan.at_steps(ks)[:, 0:3]
        adoption = Adoption(p.exchange_id, p.from_uas, "high", code, k, mine, x1, tube, sep)
        self.adoptions.append(adoption)
        ok = code is not OutcomeCode.FAILED
        ev = ProtocolEvent(
            EventCode.LATE_PROPOSAL_FOLLOWED if ok else EventCode.RESOLUTION_FAILED,
            Level.WARN,
            p.from_uas,
            f"proposal {p.exchange_id:#x} came {now - p.apply_at:.3f} s after apply_at: its "
            f"revision followed from {k * cfg.dt:.3f} s, {code.name} (slack {slack:.4g} m)",
            sep,
        )
        return Actions(adoptions=(adoption,)) + self._events(ev)

    def _campc2(self, p: Proposal, k: int, x1: np.ndarray, d: np.ndarray, now: float):
        """The high's part from step ``k`` against the low's revision ``x1`` (adopted).

        Returns (outcome code, own states, slack, separation, unsmoothed note): its
        trajectory kept if the low needs no help and already clears it, else CA-MPC_2.
        """
        cfg = self.config
        ks = np.arange(k, k + cfg.horizon + 1)
        current = self.intended.at_steps(ks)
        sep0 = self._separation(x1, current)
        if not p.needs_peer and sep0 >= cfg.resolve_delta:
            return OutcomeCode.KEPT_PLAN, current, 0.0, sep0, ""
        x_plan = np.hstack([self.intended.plan.at_steps(ks)[:, 0:3], current[:, 3:6]])
        x_plan[0] = self._start_state(k)
        self._end_at_plan_velocity(x_plan, k)
        others = self._others(p.from_uas, k, current, now)
        res = self._solve(1, others, x_plan, x1, cfg.tube_radius(self.intended.plan.rho), d)
        if not res.status.has_solution:
            return OutcomeCode.FAILED, current, float("inf"), sep0, self._unsmoothed(res)
        sep = self._separation(x1, res.states)
        if res.zero_slack:
            code = OutcomeCode.REVISED
        elif sep >= cfg.resolve_delta:
            code = OutcomeCode.JOINT
        else:
            code = OutcomeCode.FAILED
        self._adopt(k, res.states)
        return code, res.states, float(res.slack), sep, self._unsmoothed(res)

    def _note_adoption(self, p: Proposal, now: float) -> Actions:
        """A low's notice of a revision it adopted alone: hold it as its newest look-ahead.

        Nothing is answered (not even a refusal: the revision is flown whatever this UAS
        says). Held, it is what this UAS' conflict checks and CA-MPCs see of that UAS
        from now on, rather than from the low's next broadcast look-ahead.
        """
        cfg = self.config
        n1 = cfg.horizon + 1
        k_a = on_grid(p.apply_at, cfg.dt)
        problem = ""
        if not yields_to(p.revised.priority, p.from_uas, cfg.priority, self.uas_id):
            problem = f"sender priority {p.revised.priority} does not yield"
        elif k_a is None or abs(p.revised.t0 - p.apply_at) > 1e-6:
            problem = f"apply_at {p.apply_at!r} is not a step boundary"
        elif p.revised.states.shape != (n1, 6):
            problem = f"revised states of shape {p.revised.states.shape}, expected {(n1, 6)}"
        if problem:
            return self._events(
                ProtocolEvent(
                    EventCode.BAD_INPUT,
                    Level.WARN,
                    p.from_uas,
                    f"adoption notice {p.exchange_id:#x} ignored: {problem}",
                )
            )
        held = self._peers.get(p.from_uas)
        if held is None or p.revised.t0 >= held.la.t0:
            self._peers[p.from_uas] = PeerView(p.revised, now)
        if self.intended is None:
            return Actions()
        mine = self.intended.at_steps(np.arange(k_a, k_a + n1))
        sep = self._separation(p.revised.states, mine)
        return self._events(
            ProtocolEvent(
                EventCode.ADOPTION_NOTED,
                Level.INFO if sep >= cfg.resolve_delta else Level.WARN,
                p.from_uas,
                f"exchange {p.exchange_id:#x}: uas {p.from_uas} adopted its zero-slack "
                f"revision at {p.apply_at:.3f} s; {sep:.4f} m from this UAS' current "
                "trajectory",
                sep,
            )
        )
