"""Conflict detection (Algorithm 1, step 1): which conflict this UAS resolves, and when.

:class:`ConflictDetection` is the part of
:class:`~l2f_deconflict.protocol.agent.ProtocolAgent` that compares its intended
trajectory with the look-aheads it holds over the exchange window and builds the
:class:`~l2f_deconflict.protocol.messages.DecisionRequest` of the conflict to resolve.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from l2f_deconflict.case import ConflictCase
from l2f_deconflict.lookahead import yields_to
from l2f_deconflict.protocol.grid import grid_index
from l2f_deconflict.protocol.messages import DecisionRequest, LookAheadData, Source
from l2f_deconflict.protocol.peers import peer_states_tube, peer_window


class ConflictDetection:
    """Part of :class:`~l2f_deconflict.protocol.agent.ProtocolAgent`: finding conflicts.

    Uses the agent's ``config``, ``intended``, ``_peers``, ``_pending``, ``_blocked``,
    ``_unanswered``, ``_failed_at`` and the caches ``_checks`` and ``_window``.
    """

    def conflict_request(self, now: float, peer: int | None = None) -> DecisionRequest | None:
        """The conflict this (lower-priority) UAS resolves now, if any (step 1).

        ``peer``: the UAS whose look-ahead just arrived. Only a conflict with it can be
        new, so unless it has one the answer is None at the cost of one check (the
        others were answered on their own arrival or at the cycle); with one, every peer
        is compared as at the cycle, so the earliest conflict is still the one resolved.
        After a CA-MPC_1 without a solution a look-ahead does not start another exchange
        in the same step: its start state and tube are the ones just found wanting (a
        UAS knocked out of its tube would otherwise fail one solve per peer look-ahead,
        three to four a cycle, on a host already late); the next cycle tries again.
        """
        if self.intended is None or self._pending is not None:
            return None
        k_a, ks, mine = self._own_window(now)
        if peer is not None and (
            k_a == self._failed_at or not self._peer_hits([peer], now, k_a, ks, mine)
        ):
            return None
        best = None
        for uid, hit in self._peer_hits(sorted(self._peers), now, k_a, ks, mine).items():
            if best is None or hit[0] < best[0]:
                best = (hit[0], uid, hit[1], hit[2])
        if best is None:
            return None
        return self._request(best, k_a, ks, mine, now)

    def unanswered_request(self, now: float) -> DecisionRequest | None:
        """``high_acts_after_s``: a conflict with a lower-priority peer it leaves unanswered.

        Checked at the cycle, against the peers that yield to this UAS: a conflict seen
        for ``high_acts_after_s`` without a proposal or notice from that peer is resolved
        by this UAS alone (:meth:`begin_exchange` adopts its CA-MPC_1 revision, slack or
        not, and sends nothing). Over an asymmetric link the high hears the conflict and
        the low does not: at 40 % frame loss, one vehicle of a head-on can hear none of
        its peer's look-aheads for 16 s while the peer hears its own.
        """
        cfg = self.config
        if cfg.high_acts_after_s <= 0 or self.intended is None or self._pending is not None:
            return None
        k_a, ks, mine = self._own_window(now)
        lows = [
            uid
            for uid, view in sorted(self._peers.items())
            if view.expires_at >= now
            and not yields_to(cfg.priority, self.uas_id, view.la.priority, uid)
            and view.la.t0 >= self._blocked.get(uid, -np.inf) - 1e-9
        ]
        hits = self._check_peers(mine, [self._peers[u].la for u in lows], ks) if lows else []
        best = None
        for uid, hit in zip(lows, hits, strict=True):
            if hit is None:
                self._unanswered.pop(uid, None)
                continue
            since = self._unanswered.setdefault(uid, now)
            if now - since >= cfg.high_acts_after_s - 1e-9 and (best is None or hit[0] < best[0]):
                best = (hit[0], uid, hit[1], hit[2])
        for uid in set(self._unanswered) - set(lows):
            del self._unanswered[uid]  # expired or since resolved
        if best is None:
            return None
        return replace(self._request(best, k_a, ks, mine, now), alone=True)

    def _own_window(self, now: float) -> tuple[int, np.ndarray, np.ndarray]:
        """(k_a, its steps, this UAS' intended states on them) for a request at ``now``."""
        cfg = self.config
        k_a = grid_index(now, cfg.dt) + cfg.lead_steps
        ks = np.arange(k_a, k_a + cfg.horizon + 1)
        # Called on every peer look-ahead: the own window is built once per step and intent.
        window_key = (k_a, self._intent_version)
        if self._window is None or self._window[0] != window_key:
            self._window = (window_key, self.intended.at_steps(ks))
        return k_a, ks, self._window[1]

    def _request(self, best: tuple, k_a: int, ks: np.ndarray, mine: np.ndarray, now: float):
        """The DecisionRequest of conflict ``best`` = (first step, peer, its states, gap)."""
        cfg = self.config
        first, uid, theirs, gap = best
        la = self._peers[uid].la
        mine = mine.copy()
        mine[0] = self._start_state(k_a)
        tube = self.intended.plan.at_steps(ks)[:, 0:3]
        t_a = k_a * cfg.dt
        low = LookAheadData(
            self.uas_id,
            int(cfg.priority),
            self._sequence,
            Source.PLAN,
            t_a,
            cfg.dt,
            cfg.tube_radius(self.intended.plan.rho),
            cfg.validity_s,
            mine,
            tube,
        )
        high = LookAheadData(
            uid,
            la.priority,
            la.sequence,
            la.source,
            t_a,
            cfg.dt,
            cfg.tube_radius(la.rho),
            la.validity,
            theirs,
            peer_states_tube(la, ks, cfg.dt),
        )
        case = ConflictCase(mine, theirs, low.rho, high.rho, cfg.resolve_delta, cfg.dt)
        return DecisionRequest(
            uid, k_a, first, gap, low, high, case, now, self._peers[uid].received_at
        )

    def _peer_hits(
        self, uids: list[int], now: float, k_a: int, ks: np.ndarray, mine: np.ndarray
    ) -> dict[int, tuple]:
        """:meth:`_check_peers` answers of the live peers of ``uids`` this UAS yields to.

        Returns {uid: (first conflict step, peer states, min gap)} for those in conflict,
        in the order of ``uids``. Within one step and for unchanged trajectories the
        answer is the same, so it is cached: a look-ahead of one peer then costs one
        check, not one per peer; the peers not cached are checked in one batch (at a
        cycle's new step, all of them: 0.8 ms for 16 peers of 32 UAS converging, against
        2.2 ms one at a time; ``benchmarks/bench_conflict_checks.py``).
        """
        hits, todo = {}, []
        for uid in uids:
            view = self._peers.get(uid)
            if view is None:
                continue
            la = view.la
            if view.expires_at < now or not yields_to(
                self.config.priority, self.uas_id, la.priority, uid
            ):
                continue
            if la.t0 < self._blocked.get(uid, -np.inf) - 1e-9:
                continue  # its newest look-ahead predates our last exchange's adoption
            key = (la.sequence, la.t0, k_a, self._intent_version)
            cached = self._checks.get(uid)
            if cached is None or cached[0] != key:
                todo.append((uid, key, la))
            elif cached[1] is not None:
                hits[uid] = cached[1]
        if todo:
            for (uid, key, _), hit in zip(
                todo, self._check_peers(mine, [la for _, _, la in todo], ks), strict=True
            ):
                self._checks[uid] = (key, hit)
                if hit is not None:
                    hits[uid] = hit
        return {uid: hits[uid] for uid in uids if uid in hits}

    def _check_peers(self, mine: np.ndarray, las: list[LookAheadData], ks: np.ndarray):
        """Per look-ahead of ``las``: (first conflict step, peer states, min gap) or None.

        A peer beyond ``comm_range`` at the window's start is not in conflict; the others
        are checked against ``mine`` in one pass (:meth:`_meets`).
        """
        cfg = self.config
        theirs = [peer_window(la, int(ks[0]), len(ks), cfg.dt) for la in las]
        near = [
            i
            for i, th in enumerate(theirs)
            if np.max(np.abs(mine[0, 0:3] - th[0, 0:3])) <= cfg.comm_range
        ]
        out = [None] * len(las)
        if near:
            first, gap = self._meets(mine, [theirs[i] for i in near], cfg.resolve_delta, True)
            for i, f, g in zip(near, first, gap, strict=True):
                if f >= 0:
                    out[i] = (int(f), theirs[i], float(g))
        return out
