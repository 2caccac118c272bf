"""What the agents exchange and report: look-aheads, proposals, outcomes, events, ids.

The dataclasses are the core form of the ``l2f_interfaces`` messages
(:mod:`l2f_deconflict.nodes.conversions` converts them); :class:`Actions` is what every
call of a :class:`~l2f_deconflict.protocol.agent.ProtocolAgent` returns.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum, StrEnum

import numpy as np

from l2f_deconflict.case import ConflictCase


def exchange_id(epoch: int, counter: int) -> int:
    """The id of a sender's exchange: ``(epoch << 32) | counter``, 32 bits each.

    ``epoch`` changes when the sender restarts, so the ids of a restarted UAS never
    repeat those its peers remember from before.
    """
    return ((int(epoch) & 0xFFFFFFFF) << 32) | (int(counter) & 0xFFFFFFFF)


class Source(IntEnum):
    """Where a look-ahead comes from (``LookAhead.SOURCE_*``)."""

    PLAN = 0
    REVISED = 1


class OutcomeCode(IntEnum):
    """Answer of the higher-priority UAS (``ResolutionOutcome.OUTCOME_*``)."""

    KEPT_PLAN = 0
    REVISED = 1
    JOINT = 2
    FAILED = 3
    REJECTED = 4


class Level(IntEnum):
    """Severity of an event (``Event.LEVEL_*``)."""

    INFO = 0
    WARN = 1
    ERROR = 2


class EventCode(StrEnum):
    """Codes of the events the protocol reports (``Event.code``)."""

    PLAN_RECEIVED = "plan_received"
    CONFLICT_DETECTED = "conflict_detected"
    DECISIONS = "decisions"
    FALLBACK_POLICY = "fallback_policy"
    PROPOSAL_SENT = "proposal_sent"
    RESOLVED = "resolved"
    RESOLUTION_FAILED = "resolution_failed"
    EXCHANGE_REJECTED = "exchange_rejected"
    EXCHANGE_TIMEOUT = "exchange_timeout"
    LATE_OUTCOME = "late_outcome"
    DUPLICATE = "duplicate_rejected"
    STALE = "stale_rejected"
    PEER_EXPIRED = "peer_expired"
    CAMPC_FAILED = "campc_failed"
    BAD_INPUT = "bad_input"
    RESOLUTION_LATENCY = "resolution_latency"
    """Emitted by the node (wall clock) [s]: from the look-ahead reception (or the cycle)
    that revealed the conflict to the low's adoption of the revision."""
    ADOPTION_NOTED = "adoption_noted"
    """The high of a conflict received a low's notice that it adopted a zero-slack
    revision (``adopt_when_clear``); value: the revision's separation to the high's
    current trajectory [m]."""
    PEERS_MISSING = "peers_missing"
    """Emitted by the node at start-up: it reported its plan held after ``peer_wait_s``
    without having discovered the look-ahead broadcasters of all ``fleet_size`` UAS;
    value: how many it had."""
    REPEAT_ANSWERED = "repeat_answered"
    """The high got a proposal again (``repeat_proposal``: its outcome may have been lost)
    and sent the same outcome again."""
    UNANSWERED_CONFLICT = "unanswered_conflict"
    """A high resolved alone a conflict its lower-priority peer left unanswered
    (``high_acts_after_s``); value: the separation to the peer's look-ahead [m]."""
    LATE_PROPOSAL_FOLLOWED = "late_proposal_followed"
    """The high got a proposal after its ``apply_at`` and revised against it from its next
    step (``follow_late_proposal``); value: the pair's separation [m]."""
    CONFLICT_DURATION = "conflict_duration"
    """Emitted by the node (wall clock) [s]: from the first exchange of a run of exchanges
    with one peer (rejected ones retried within ``CONFLICT_RUN_GAP_S``) to the adoption
    that ends it: what a conflict costs when the peer is contended."""


@dataclass(frozen=True)
class LookAheadData:
    """Core form of a LookAhead message.

    Attributes
    ----------
    uas_id, priority, sequence : int
        Sender, its priority, its broadcast counter.
    source : Source
        Plan or revised.
    t0, dt : float
        Time of step 0 and step [s].
    rho : float
        Tube radius of the sender's mission plan [m].
    validity : float
        Expires at ``t0 + validity`` [s].
    states : (N+1, 6) array
        Intended states [m, m/s, ENU].
    tube_centers : (N+1, 3) array
        Mission-plan positions at the same steps [m].
    """

    uas_id: int
    priority: int
    sequence: int
    source: Source
    t0: float
    dt: float
    rho: float
    validity: float
    states: np.ndarray
    tube_centers: np.ndarray

    @property
    def expires_at(self) -> float:
        """Time after which the look-ahead is no longer used [s]."""
        return self.t0 + self.validity


@dataclass(frozen=True)
class Proposal:
    """ResolutionProposal: the lower-priority UAS' decisions, revision and slack.

    ``adopted``: the low has adopted the revision already (``adopt_when_clear``, zero
    slack): the proposal is a notice that the high holds as the low's newest look-ahead
    and answers nothing.
    """

    from_uas: int
    to_uas: int
    exchange_id: int
    from_lookahead_sequence: int
    to_lookahead_sequence: int
    apply_at: float
    decisions: np.ndarray
    policy: str
    slack: float
    needs_peer: bool
    revised: LookAheadData
    adopted: bool = False


@dataclass(frozen=True)
class Outcome:
    """ResolutionOutcome: the higher-priority UAS' answer."""

    from_uas: int
    to_uas: int
    exchange_id: int
    apply_at: float
    outcome: OutcomeCode
    slack: float
    min_separation: float
    revised: LookAheadData | None


@dataclass(frozen=True)
class ProtocolEvent:
    """Something for ``/l2f/events``: code, level, peer (0: none), detail, value."""

    code: EventCode
    level: Level
    peer: int = 0
    detail: str = ""
    value: float = 0.0


@dataclass(frozen=True)
class Adoption:
    """A revision this UAS adopted.

    Attributes
    ----------
    exchange_id, peer : int
        The exchange and the other UAS.
    role : str
        ``"low"`` or ``"high"``.
    outcome : OutcomeCode
        Final outcome (``REJECTED`` never adopts; a timeout is recorded as ``FAILED``
        with ``timed_out``).
    first_step : int
        Grid index k_a of ``apply_at``.
    mine, theirs : (N+1, 6) arrays
        This UAS' adopted states and the peer's states of the same steps as this UAS
        knows them [m, m/s].
    tube_centers : (N+1, 3) array
        This UAS' mission plan at those steps [m].
    min_separation : float
        ``min_k |p_mine - p_theirs|_inf`` [m].
    timed_out : bool
        Adopted alone after an exchange timeout.
    """

    exchange_id: int
    peer: int
    role: str
    outcome: OutcomeCode
    first_step: int
    mine: np.ndarray
    theirs: np.ndarray
    tube_centers: np.ndarray
    min_separation: float
    timed_out: bool = False


@dataclass(frozen=True)
class Actions:
    """What the node must do after a call: send, adopt (already applied), report."""

    proposals: tuple[Proposal, ...] = ()
    outcomes: tuple[Outcome, ...] = ()
    adoptions: tuple[Adoption, ...] = ()
    events: tuple[ProtocolEvent, ...] = ()

    def __add__(self, other: Actions) -> Actions:
        """Concatenate two action sets."""
        return Actions(
            self.proposals + other.proposals,
            self.outcomes + other.outcomes,
            self.adoptions + other.adoptions,
            self.events + other.events,
        )


@dataclass(frozen=True)
class DecisionRequest:
    """A conflict the lower-priority UAS will resolve: what the CR service needs.

    Attributes
    ----------
    peer : int
        The higher-priority UAS.
    first_step : int
        Grid index k_a of the window start (= ``apply_at / dt``).
    first_conflict : int
        First conflicting step inside the window (0..N).
    min_gap : float
        Smallest planned inf-norm distance in the window [m].
    low, high : LookAheadData
        The two intended trajectories over the window (low's step 0 is its CA-MPC start
        state), as the ResolveConflict request carries them.
    case : ConflictCase
        The same as a core case (``x1`` = low).
    created_at : float
        Time of the cycle [s].
    lookahead_received_at : float
        When the peer's look-ahead that shows the conflict was received [s].
    alone : bool
        From :meth:`ProtocolAgent.unanswered_request`: this UAS is the pair's high and
        resolves alone (``low`` is then this UAS, ``high`` the peer, as for any reviser).
    """

    peer: int
    first_step: int
    first_conflict: int
    min_gap: float
    low: LookAheadData
    high: LookAheadData
    case: ConflictCase
    created_at: float
    lookahead_received_at: float = float("nan")
    alone: bool = False
