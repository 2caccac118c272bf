"""Look-ahead windows, time alignment, the priority rule and peer bookkeeping (no ROS).

A look-ahead is the slice of a trajectory over the next N steps, starting at the step
boundary at or before "now". Peers broadcast theirs at their own step boundaries; to compare
two look-aheads step by step (Definition 1) the peer's is resampled at our step times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Window:
    """A look-ahead: states at ``t0 + k dt``, k = 0..N.

    Attributes
    ----------
    t0 : float
        Time of step 0 [s].
    dt : float
        Step [s].
    states : (N+1, 6) array
        ``[p, v]`` [m, m/s, ENU].
    first_step : int
        Index of step 0 in the trajectory the window was cut from.
    """

    t0: float
    dt: float
    states: np.ndarray
    first_step: int


def cut_window(states: np.ndarray, t0: float, dt: float, now: float, horizon: int) -> Window:
    """Window of ``horizon`` steps starting at the step boundary at or before ``now``.

    Before the trajectory starts the window starts at its first state; past its end the
    vehicle is taken to hover at the final position (zero velocity).

    Parameters
    ----------
    states : (K, 6) array
        Whole trajectory [m, m/s], state k at ``t0 + k dt``.
    t0, dt, now : float
        Trajectory start, step and current time [s].
    horizon : int
        N, the number of steps after step 0 (>= 1).
    """
    states = np.asarray(states, dtype=float)
    if states.ndim != 2 or states.shape[1] != 6 or states.shape[0] < 1:
        raise ValueError(f"states must have shape (K, 6), got {states.shape}")
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon}")
    k0 = max(0, int(np.floor((now - t0) / dt + 1e-9)))
    idx = np.arange(k0, k0 + horizon + 1)
    out = states[np.minimum(idx, states.shape[0] - 1)].copy()
    out[idx >= states.shape[0], 3:6] = 0.0
    return Window(t0=t0 + k0 * dt, dt=dt, states=out, first_step=k0)


def resample(window: Window, t0: float, dt: float, steps: int) -> np.ndarray:
    """States of ``window`` at times ``t0 + k dt``, k = 0..steps (linear, ends held).

    Returns
    -------
    (steps+1, 6) array [m, m/s].
    """
    t_src = window.t0 + window.dt * np.arange(window.states.shape[0])
    t_new = t0 + dt * np.arange(steps + 1)
    return np.column_stack([np.interp(t_new, t_src, window.states[:, c]) for c in range(6)])


def yields_to(priority: int, uas_id: int, peer_priority: int, peer_id: int) -> bool:
    """Algorithm 1's priority rule, evaluated identically by both UAS of a pair.

    The UAS with the lower ``(priority, uas_id)`` pair (lexicographic) is the paper's
    UAS 1: it solves its CA-MPC first and asks for the decisions.
    """
    if uas_id == peer_id:
        raise ValueError(f"a UAS cannot yield to itself (uas_id {uas_id})")
    return (priority, uas_id) < (peer_priority, peer_id)


@dataclass
class PeerRecord:
    """The newest look-ahead heard from one peer and when it expires."""

    window: Window
    priority: int
    rho: float
    sequence: int
    expires_at: float


class PeerTable:
    """Newest look-ahead of each peer; a peer silent past its validity drops out."""

    def __init__(self) -> None:
        self._peers: dict[int, PeerRecord] = {}

    def update(self, uas_id: int, record: PeerRecord) -> bool:
        """Store ``record`` unless it is older than what is held; True if stored."""
        held = self._peers.get(uas_id)
        if (
            held is not None
            and record.sequence <= held.sequence
            and (record.window.t0 <= held.window.t0)
        ):
            return False
        self._peers[uas_id] = record
        return True

    def expire(self, now: float) -> list[int]:
        """Drop peers whose look-ahead expired at ``now``; returns their ids."""
        gone = [uid for uid, rec in self._peers.items() if rec.expires_at < now]
        for uid in gone:
            del self._peers[uid]
        return gone

    def items(self):
        """(uas_id, PeerRecord) pairs, by id."""
        return sorted(self._peers.items())

    def __len__(self) -> int:
        return len(self._peers)
