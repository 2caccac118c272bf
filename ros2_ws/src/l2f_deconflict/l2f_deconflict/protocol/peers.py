"""Peer tracking: the look-aheads held of the other UAS, their states on the grid, distances.

Module functions evaluate a peer's look-ahead on the grid (extrapolated at constant
velocity past its end); :class:`PeerTracking` is the part of
:class:`~l2f_deconflict.protocol.agent.ProtocolAgent` that holds them and measures how
close a trajectory comes to them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from l2f_core.geometry import (
    bridge_opposite_faces,
    continuous_separation,
    first_continuous_conflicts,
    separation_inf,
)
from l2f_deconflict.policies import greedy_decisions
from l2f_deconflict.protocol.grid import on_grid
from l2f_deconflict.protocol.messages import Actions, LookAheadData

_SUBSTEPS = 20
"""Evaluation points per step of the between-samples separation checks."""


def peer_states(la: LookAheadData, ks: np.ndarray, dt: float) -> np.ndarray:
    """(len(ks), 6) peer states at grid indices ``ks``; past its end: constant velocity.

    On the common grid the samples are taken exactly; a peer on another step is
    interpolated linearly in time.
    """
    ks = np.asarray(ks)
    if len(ks) and _consecutive(ks):
        return peer_window(la, int(ks[0]), len(ks), dt)
    return _peer_states_general(la, ks, dt)


def peer_window(la: LookAheadData, first: int, length: int, dt: float) -> np.ndarray:
    """:func:`peer_states` at the ``length`` consecutive grid indices from ``first``.

    The same values, without checking that the indices are consecutive: a receiver runs
    this for every peer check, where each small numpy operation counts.
    """
    n = la.states.shape[0]
    k0 = on_grid(la.t0, dt) if abs(la.dt - dt) < 1e-12 else None
    if k0 is not None and k0 <= first < k0 + n:
        lo = first - k0
        inside = min(length, n - lo)
        if inside == length:
            return la.states[lo : lo + length].copy()  # a window inside it
        t_end = la.t0 + la.dt * (n - 1)
        # A window running past its end (the usual case: it starts lead_steps ahead),
        # unless rounding of t0 puts its last sample past the end too.
        if dt * float(first + inside - 1) <= t_end + 1e-9:
            out = np.empty((length, 6))
            out[:inside] = la.states[lo:]
            t_late = dt * np.arange(first + inside, first + length, dtype=float) - t_end
            out[inside:, 0:3] = la.states[-1, 0:3] + t_late[:, None] * la.states[-1, 3:6]
            out[inside:, 3:6] = la.states[-1, 3:6]
            return out
    return _peer_states_general(la, np.arange(first, first + length), dt)


def _peer_states_general(la: LookAheadData, ks: np.ndarray, dt: float) -> np.ndarray:
    """:func:`peer_states` for any indices: clipped samples or interpolation, the tail."""
    n = la.states.shape[0]
    k0 = on_grid(la.t0, dt) if abs(la.dt - dt) < 1e-12 else None
    t = dt * np.asarray(ks, dtype=float)
    if k0 is not None:
        idx = np.asarray(ks, dtype=np.int64) - k0
        out = la.states[np.clip(idx, 0, n - 1)].copy()
    else:
        ts = la.t0 + la.dt * np.arange(n)
        out = np.column_stack([np.interp(t, ts, la.states[:, c]) for c in range(6)])
    t_end = la.t0 + la.dt * (n - 1)
    late = t > t_end + 1e-9
    out[late, 0:3] = la.states[-1, 0:3] + np.outer(t[late] - t_end, la.states[-1, 3:6])
    out[late, 3:6] = la.states[-1, 3:6]
    return out


def _consecutive(ks: np.ndarray) -> bool:
    """True if ``ks`` (integers) are consecutive and increasing."""
    # Slices, not np.diff: this runs for every peer check, and np.diff costs ~10 us.
    return bool(ks[-1] - ks[0] == len(ks) - 1 and (ks[1:] - ks[:-1] == 1).all())


def min_separation(a: np.ndarray, b: np.ndarray, dt: float | None = None) -> float:
    """``min_k |p_a,k - p_b,k|_inf`` of two (N+1, >=3) arrays [m].

    With ``dt`` (states ``(N+1, 6)``) the minimum is taken between the samples too
    (:func:`~l2f_core.geometry.continuous_separation`).
    """
    if dt is not None:
        return float(np.min(continuous_separation(a, b, dt)))
    return float(np.min(separation_inf(a[:, 0:3], b[:, 0:3])))


def peer_states_tube(la: LookAheadData, ks: np.ndarray, dt: float) -> np.ndarray:
    """(len(ks), 3) tube centres of a peer look-ahead at grid indices ``ks`` (held ends)."""
    centres = LookAheadData(
        la.uas_id,
        la.priority,
        la.sequence,
        la.source,
        la.t0,
        la.dt,
        la.rho,
        la.validity,
        np.hstack([la.tube_centers, np.zeros_like(la.tube_centers)]),
        la.tube_centers,
    )
    return peer_states(centres, ks, dt)[:, 0:3]


@dataclass
class PeerView:
    """A peer's look-ahead as this UAS holds it, with its reception time [s]."""

    la: LookAheadData
    received_at: float = 0.0

    @property
    def expires_at(self) -> float:
        """When the look-ahead stops being used [s]."""
        # A look-ahead cut before its plan starts has a future t0: count from reception.
        return min(self.la.t0, self.received_at) + self.la.validity


class PeerTracking:
    """Part of :class:`~l2f_deconflict.protocol.agent.ProtocolAgent`: the peers it holds.

    Uses the agent's ``config``, ``stats``, ``_peers`` (uas_id -> :class:`PeerView`) and
    ``_others_pool``.
    """

    def peer_lookahead(self, uas_id: int) -> LookAheadData | None:
        """The look-ahead this UAS holds of peer ``uas_id`` (None: none, or expired)."""
        view = self._peers.get(int(uas_id))
        return None if view is None else view.la

    def on_lookahead(self, la: LookAheadData, now: float) -> Actions:
        """Hold a peer's look-ahead: the one received last replaces the one held.

        Each UAS' look-aheads reach the shared topic through one writer (its broadcast
        node, relaying its CA-MPC node or, without one, cutting its plan), and DDS keeps
        a writer's order, so the last received is the newest; the two sources number
        their look-aheads independently, so sequence numbers are not compared here. A
        repeated copy (same sequence and t0) does not refresh the expiry.
        """
        if la.uas_id == self.uas_id:
            return Actions()
        held = self._peers.get(la.uas_id)
        if held is not None and la.sequence == held.la.sequence and la.t0 == held.la.t0:
            self.stats.counts["lookahead_duplicate"] += 1
            return Actions()
        self._peers[la.uas_id] = PeerView(la, now)
        return Actions()

    def _others(self, pair_peer: int, k_a: int, mine: np.ndarray, now: float) -> list:
        """Further peers for a CA-MPC (``avoid_others``): (states, greedy faces), nearest first.

        With ``others_rule`` "nearest" the ``avoid_others`` nearest within ``2
        resolve_delta`` of ``mine``, else every live one (the pool :meth:`_solve` adds from).
        """
        cfg = self.config
        if cfg.avoid_others <= 0:
            return []
        ks = np.arange(k_a, k_a + cfg.horizon + 1)
        live = [
            (uid, peer_states(view.la, ks, cfg.dt))
            for uid, view in sorted(self._peers.items())
            if uid != pair_peer and view.expires_at >= now
        ]
        met, gap = self._meets(mine, [t for _, t in live], 2.0 * cfg.resolve_delta, gaps=True)
        near = [
            (gap[i] if met[i] >= 0 else np.inf, uid, theirs)
            for i, (uid, theirs) in enumerate(live)
            if met[i] >= 0 or cfg.others_rule == "violated"
        ]
        out = []
        for _, _, theirs in sorted(near, key=lambda t: t[:2])[: self._others_pool]:
            z = mine[:, 0:3] - theirs[:, 0:3]
            d = greedy_decisions(z, cfg.resolve_delta)
            if cfg.segment_separation:
                d = bridge_opposite_faces(d, z, cfg.resolve_delta)
            out.append((theirs, d))
        return out

    def _meets(self, a: np.ndarray, others: list, limit: float, gaps: bool = False):
        """First step at which ``a`` comes closer than ``limit`` to each of ``others``.

        Between samples too if configured (as :meth:`_separation`); all in one pass.
        Returns the (P,) first conflict steps (-1: none), and with ``gaps`` also the (P,)
        minimum gaps [m] (meaningful where a step is given).
        """
        if not others:
            empty = np.empty(0, dtype=np.int64)
            return (empty, np.empty(0)) if gaps else empty
        xs = np.stack(others)
        if self.config.segment_separation:
            first, gap = first_continuous_conflicts(a, xs, self.config.dt, limit, _SUBSTEPS)
        else:
            sep = separation_inf(a[None, :, 0:3], xs[:, :, 0:3])
            close = sep < limit
            first = np.where(close.any(axis=1), close.argmax(axis=1), -1)
            gap = sep.min(axis=1)
        return (first, gap) if gaps else first

    def _meets_further(self, states: np.ndarray, others: list) -> bool:
        """Whether ``states`` come within ``resolve_delta`` of a further peer of ``others``."""
        return bool(
            np.any(self._meets(states, [o[0] for o in others], self.config.resolve_delta) >= 0)
        )

    def _separation(self, a: np.ndarray, b: np.ndarray) -> float:
        """Minimum separation of two state arrays, between samples too if configured."""
        return min_separation(a, b, self.config.dt if self.config.segment_separation else None)
