"""The decentralised pairwise protocol of Algorithm 1, as a per-UAS state machine (no ROS).

One :class:`ProtocolAgent` runs on every UAS. It is fed with the mission plan, peers'
look-aheads, proposals, outcomes, odometry and the current time, and answers with
:class:`Actions`: messages to send, revisions adopted, events for the record. The node
(:mod:`l2f_deconflict.nodes.ca_mpc_node`) only converts messages and keeps the clock.

Time grid
    Every UAS steps at the same boundaries ``t_k = k dt`` (k integer, ROS time), so two
    look-aheads are compared step by step without interpolation, and the two revised
    trajectories of an exchange live on the same steps (the model's steps). The mission
    plan, sampled from an arbitrary ``t0``, is resampled once onto this grid (cubic
    Hermite on its positions and velocities, sub-millimetre on min-jerk legs); that
    resampled plan is the tube centre ``P_j`` of every CA-MPC: tubes ALWAYS refer to the
    mission plan, never to a revised trajectory.

Intended trajectory
    One state per grid step: the plan, overwritten from step ``k_a`` on by each adopted
    revision (N+1 states; afterwards the plan resumes, through a blend of up to 1 s that
    stays in the CA-MPC's tube). Before the plan
    starts and after it ends the UAS hovers. A setpoint at time t is the exact ZOH
    evaluation between steps ``floor(t/dt)`` and the next (position, velocity,
    acceleration feed-forward ``(v_{k+1} - v_k) / dt``).

Priority rule (:func:`l2f_deconflict.lookahead.yields_to`)
    The UAS with the lower ``(priority, uas_id)`` is the paper's UAS 1 ("low"); both
    evaluate the same rule on the priorities carried in the look-aheads.

Exchange (one at a time per UAS)
    1. Low, at a cycle at time t: ``k_a = floor(t/dt) + lead_steps``; over steps
       ``k_a..k_a+N`` it compares its intended trajectory with each peer it yields to
       (peer look-ahead, extrapolated at constant velocity past its end). The conflict
       with the earliest first step (ties: lowest peer id) is resolved; the others wait.
    2. Low gets the decisions d for that window (:meth:`conflict_request` gives the
       window; the node asks the ResolveConflict service; a missing, late or invalid
       answer is replaced, in the same cycle, by the local fallback policy: event
       ``fallback_policy``), solves CA-MPC_1 (prty -1) from its start state, and sends a
       :class:`Proposal` (exchange id, both look-ahead sequences, ``apply_at = k_a dt``,
       d, its revision, its slack). With ``adopt_when_clear`` a revision of zero slack is
       adopted from ``k_a`` at once (Algorithm 1's first "Done") and the proposal goes
       as a notice (``adopted``): the high holds the revision as the low's newest
       look-ahead and answers nothing, and the exchange ends here.
    3. High validates it (addressed to it, not a duplicate, sender yields to it,
       ``apply_at`` on the grid and still ahead, built on its current trajectory, high
       not busy), keeps its trajectory if the slack is zero and the exact check on its
       actual trajectory separates (``KEPT_PLAN``), else solves CA-MPC_2 (prty +1)
       against the low's revision and adopts the result from ``k_a``
       (``REVISED``: zero slack; ``JOINT``: exact check separates; ``FAILED``: neither,
       the least-slack revision is adopted anyway, a UAS must fly something). It answers
       with an :class:`Outcome`; anything invalid is answered ``REJECTED``.
    4. Low, on the outcome (same exchange id, before ``apply_at``), adopts its revision
       from ``k_a`` (after ``REJECTED``: nothing, it retries at a later cycle). Both
       therefore switch at the same step boundary ``apply_at``.

Degradation
    * No outcome by ``apply_at`` (``exchange_timeout``): the low resolves alone against
      the peer's last look-ahead with the full delta, i.e. it adopts its CA-MPC_1
      revision (computed exactly against that look-ahead). Whether or not the high got
      the proposal, the pair flown is then one Algorithm 1 considered. For the same
      reason a high whose CA-MPC_2 finishes after ``apply_at`` (a proposal accepted just
      in time) still adopts its answer: the low flies x1' in every case but
      ``REJECTED``, and x2' was computed against x1'.
    * With ``high_acts_after_s`` a high resolves alone a conflict with a lower-priority
      peer that has sent nothing about it for that long (it may not hear the high).
    * With ``follow_late_proposal`` a high that gets a proposal after its ``apply_at``
      revises against it from its next step (its low, timed out, flies that revision).
    * A peer silent longer than its look-ahead validity is dropped (``peer_expired``):
      its look-ahead expires at ``t0 + validity`` (counted from reception when t0 is
      still ahead, as for a look-ahead cut before its plan starts).
    * With ``repeat_proposal`` a low still unanswered at its next cycle sends the same
      proposal again, and the high answers a repeat with the outcome it gave (lossy links:
      a lost message costs a cycle, not the exchange).
    * A late, duplicated, stale or misaddressed proposal/outcome is never applied: ids
      are ``(session << 32) | counter`` per sender, every handled id is remembered, an
      outcome must match the pending exchange and arrive before ``apply_at``.
    * After an exchange with a peer, conflicts with it are not re-examined until a
      look-ahead of the peer cut at or after ``apply_at`` arrives (older ones predate
      its adoption).

More than two UAS
    Pairs are resolved one at a time in a deterministic order: each low starts at most
    one exchange (earliest conflict, then lowest id), a busy UAS rejects proposals
    (``busy``), the low retries at its next cycle, and after every adoption all pairs are
    re-checked with the new look-aheads (a resolution with one peer may create a
    conflict with a third, which the next cycle resolves). The priority order is total,
    so the highest-priority UAS of any set is never busy as a low and no cycle of waiting
    forms. With ``avoid_others`` each CA-MPC of an exchange also keeps apart from further
    peers (greedy faces, own slacks, weighed less than the pair's in the high's
    CA-MPC_2): by default those its revision comes within delta of, added solve after
    solve (``others_rule``), so that resolving one pair is less likely to create the next
    conflict. With ``adopt_when_clear`` a low whose CA-MPC_1 separates alone adopts at
    once, as Algorithm 1 does, instead of waiting for the high's outcome. With
    ``candidate_search`` the low does not keep proposing decisions that fail: it
    emulates the exchange (its CA-MPC_1, the peer's CA-MPC_2, both with their further
    peers) for a few alternatives and proposes the best. Measured in
    ``benchmarks/bench_protocol.py`` (``--multi-shipped``).

Flying it (improvements beside the paper, all off by default; see :class:`ProtocolConfig`)
    ``separation_margin`` / ``tube_margin`` budget the vehicles' tracking error;
    ``segment_separation`` keeps the separation between the samples (bridged decisions,
    segment rows in the CA-MPC, checks along the ZOH trajectories and, where CA-MPC_1
    alone cannot separate, the ``greedy-plus-seq`` repairs on the low side);
    ``avoid_others`` and ``candidate_search`` are for more than two UAS (above).
"""

from __future__ import annotations

import itertools
import time
from collections import Counter, OrderedDict, deque
from dataclasses import dataclass, field, replace
from enum import IntEnum, StrEnum

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from l2f_core.geometry import (
    bridge_opposite_faces,
    continuous_separation,
    first_continuous_conflicts,
    separation_inf,
)
from l2f_core.model import DoubleIntegrator
from l2f_deconflict.campc import (
    OTHERS_WEIGHT,
    CampcConfig,
    CampcResult,
    CampcSolver,
    CampcStatus,
    LpBackend,
    check_decisions,
)
from l2f_deconflict.case import ConflictCase
from l2f_deconflict.lookahead import yields_to
from l2f_deconflict.pipelines import PlusPipeline, window_candidates
from l2f_deconflict.policies import greedy_decisions, make_policy

_SUBSTEPS = 20
"""Evaluation points per step of the between-samples separation checks."""
CANDIDATE_SCORINGS = ("flown", "lp")
"""Values of :attr:`ProtocolConfig.candidate_scoring`."""
OTHERS_RULES = ("nearest", "violated")
"""Values of :attr:`ProtocolConfig.others_rule`."""
_OTHERS_ROUNDS = 3
"""Most solves of one CA-MPC under ``others_rule`` "violated"."""

_OTHERS_TIERS = (3, 8, 16, 32, 64)
"""Further-peer capacities of the CA-MPCs an agent builds: those below ``avoid_others``,
and ``avoid_others`` itself."""
HIGH_OTHERS_WEIGHT = 0.3
"""Default :attr:`ProtocolConfig.others_weight_high`. Weighed as much as the pair's (1, as
in sessions 7-9), the further peers' slacks outvote the pair's in the high's CA-MPC_2,
the exchange's last solve. With 0.3 there and 1 in CA-MPC_1, in process with 16 further
peers: fleets of 6/8/10 UAS converging on one point separated in 18/7/8 of 20 runs
(against 16/7/0), the 24-UAS circle swap in 18 of 20 as before (lowest 0.055 m against
0.004 m). 0.3 on both sides separates the converging fleets best (20/17/11) but the
circle swap in only 13 of 20 (README, session 10)."""
_EPS_STEPS = 1e-6
"""Tolerance [steps] when mapping a time onto the grid (round-off of ns timestamps)."""
_BLEND_STEPS = 10
"""Longest return from the end of a revision to the plan [steps]."""
_ANSWERS_KEPT = 256
"""Outcomes a high keeps to answer repeated proposals again (``repeat_proposal``)."""
_SLACK_TOL = 1e-6
"""Slack [m] below which an emulated exchange of the candidate search counts as clean."""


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
class ProtocolConfig:
    """Settings of one UAS' protocol agent.

    Attributes
    ----------
    uas_id : int
        This vehicle's id (> 0).
    priority : int
        Algorithm 1 priority (the lower ``(priority, uas_id)`` yields).
    horizon : int
        N, steps of a look-ahead and of an exchange window.
    dt : float
        Grid step [s] (the plans must use it).
    delta : float
        Minimum separation [m], inf-norm.
    lead_steps : int
        ``apply_at`` is this many step boundaries after the cycle's boundary: the exchange
        has at least ``(lead_steps - 1) dt`` to complete.
    validity_s : float
        A look-ahead of this UAS expires this long after its t0 [s].
    comm_range : float
        Peers farther than this at step 0 (inf-norm) are ignored [m].
    odom_timeout_s : float
        Odometry older than this is not used for the CA-MPC start state [s].
    u_max, v_max : float
        Model bounds [m/s^2, m/s].
    backend : LpBackend
        CA-MPC solver.
    fallback_policy : str
        Policy computed locally when the service is missing or late.
    separation_margin : float
        Added to ``delta`` wherever the protocol detects or resolves a conflict [m]
        (:attr:`resolve_delta`). The paper's UAS fly their trajectories exactly; a real
        vehicle tracks its setpoints with an error, so two intended trajectories exactly
        ``delta`` apart can fly closer. With tracking errors ``e_1, e_2`` (inf-norm),
        intended separation ``delta + e_1 + e_2`` keeps the flown one ``>= delta``. 0 is
        the paper.
    tube_margin : float
        The CA-MPCs keep the intended trajectory within ``rho - tube_margin`` of the plan
        [m] (at least 0), so that the flown one, off by the tracking error, stays in the
        tube ``rho`` that keeps the mission satisfied (Corollary 1). 0 is the paper.
    segment_separation : bool
        Separation between the samples too (off: the paper, which constrains the samples
        only; two UAS can then swap sides of an axis within one step, i.e. pass through
        each other): the CA-MPCs keep the face of each segment at both its ends
        (:attr:`CampcConfig.segment_separation`), decisions switching between opposite
        faces are bridged (:func:`~l2f_core.geometry.bridge_opposite_faces`) and
        every separation check is made along the ZOH trajectories
        (:func:`~l2f_core.geometry.continuous_separation`).
    avoid_others : int
        With more than two UAS, each CA-MPC of an exchange also keeps apart from up to
        this many further peers (the nearest whose look-ahead comes within ``2
        resolve_delta`` of this UAS' trajectory in the window), on the faces greedy
        picks for each, with their own slacks (``CampcSolver(n_others=...)``, built in
        sizes 3, 8, 16, ... up to this; a solve takes the smallest that holds them); 0: the
        paper's pairwise CA-MPC, which may resolve one pair into a conflict with a third.
        Dense crossings need many: a UAS among several higher-priority ones otherwise
        revises into one conflict after the other (README, session 8).
    candidate_search : int
        When CA-MPC_1 with the policy's decisions leaves slack, or separates the pair but
        comes within ``resolve_delta`` of a further peer of its pool (``avoid_others``;
        searched too since session 15: in process, 10 UAS converging on one point
        separated in 74 of 80 runs against 70, with 5 % fewer LP solves, 35 of 40
        against 30 without ``adopt_when_clear``), the low also tries up to
        this many other decision sequences (one face held over the conflict window, best
        planned margin first, bridged with ``segment_separation``) and proposes the one
        whose emulated exchange does best: its CA-MPC_1, then the peer's CA-MPC_2 as the
        peer will solve it (its tube and, with ``avoid_others``, its further peers as this
        UAS hears them), ranked by separation reached, then by the slack left in total,
        the further peers' included. It replaces the pair repair of
        ``segment_separation``. 0: the paper (the policy's decisions only). Without it,
        a policy whose decisions fail keeps proposing them cycle after cycle (e.g.
        greedy's face along an axis two UAS must cross on).
    terminal_margin : float
        Each CA-MPC ends its revision ``terminal_margin`` inside the tube with a velocity
        within ``terminal_margin`` per second of the plan's [m]
        (:attr:`CampcConfig.terminal_margin`), so that the return blend after it is long
        and gentle. 0: the paper (no terminal constraint).
    candidate_scoring : str
        How the candidate search solves its emulated exchanges when the flown CA-MPC has
        an input objective (``smooth_inputs``). ``"flown"`` (default): every emulated
        CA-MPC is the flown one, up to three LP solves each. ``"lp"`` (opt-in): every
        emulated CA-MPC (the policy's decisions and each candidate, both sides) is the
        paper's LP, one solve, and the flown CA-MPC solves only the decisions proposed (the
        slack, which ranks them, is the same: the smooth CA-MPC keeps the LP's optimal
        slack). In the case study 8.1 LP solves a proposal against 12.2, and 30 % less
        protocol CPU in the 16-UAS circle swap; but the emulated peer then answers a
        revision other than the one proposed, and 8 UAS converging on one point separated
        in 3/10 runs against 6/10 (README, session 9).
    others_weight_low, others_weight_high : float
        With ``avoid_others``, the objective weight of a metre of slack against a further
        peer relative to one against the conflict's peer
        (:attr:`CampcConfig.others_weight`), in the low's CA-MPC_1 and in the high's
        CA-MPC_2 (also where the candidate search emulates them). Default 1 and
        :data:`HIGH_OTHERS_WEIGHT`: CA-MPC_1 may leave the pair slack that CA-MPC_2 then
        takes, CA-MPC_2 is the pair's last solve.
    others_rule : str
        Which further peers a CA-MPC keeps apart from (with ``avoid_others``).
        ``"nearest"`` (sessions 8-10): the ``avoid_others`` nearest whose look-ahead comes
        within ``2 resolve_delta`` of this UAS' trajectory in the window, in every solve.
        ``"violated"`` (default): constraint generation. The CA-MPC first solves for the
        pair alone (the paper's), then adds every live further peer its revision comes
        within ``resolve_delta`` of and solves again: at most three solves
        (``_OTHERS_ROUNDS``) and ``avoid_others`` peers. A further peer the revision keeps
        clear of costs no row block and no slack, so the faces greedy picks for peers
        that never come near cannot outvote the pair's. With 16, in process: fleets of
        6/8/10 UAS converging on one point separated in 20/20/17 of 20 runs against
        18/7/8, the 24-UAS circle swap in 20 of 20 against 18 (README, session 11).
    adopt_when_clear : bool
        Where CA-MPC_1 separates the pair alone (zero slack: Algorithm 1 then leaves the
        high's trajectory as it is; with ``candidate_search``, after the search for a
        revision also clear of the further peers), the low adopts its revision at once
        and sends the proposal as a notice (``Proposal.adopted``: d, revision, slack, no answer
        expected), which the high holds as the low's newest look-ahead (event
        ``adoption_noted``, with the revision's separation to the high's current
        trajectory) until the low's next look-ahead replaces it. The exchange's round trip
        then costs neither its latency nor, on a host late on its queue, a timeout at
        ``apply_at``. What it gives up is the high's check that the revision was built on
        its current trajectory and that it is not itself changing trajectory (a later
        look-ahead shows both, and the next cycle resolves what they create). False: every
        CA-MPC_1 result is proposed and adopted with the high's outcome.
    search_alone_first : bool
        How the candidate search spends its LP solves. True: the policy's decisions and
        then each candidate are first screened by CA-MPC_1 alone (a solve that leaves
        slack against the peer stops after its first LP, ``CampcSolver.solve(screen=)``),
        and the first that separates the pair with no slack against the further peers
        either is taken at once; only when none does are the emulated exchanges of the
        ranking solved, in the same order and with the same ranking as with False. The
        two differ where the policy's decisions would have separated with the peer's
        help: True then takes a candidate the low flies alone (no CA-MPC_2, no round
        trip). In process, the case study's 20 runs: 3.5 LP solves an exchange against
        7.0, 20/20 separated either way; but 8 and 10 UAS converging on one point separated in
        37/40 and 33/40 runs against 40/40 and 34/40, with more LP solves (the low spends
        its tube on one conflict alone and has none left for the next), so the shipped
        case study and 2-UAS scenarios set it, the circle swap does not. False: the
        policy's decisions' emulated exchange first (sessions 7-11).
    repeat_proposal : bool
        A low still waiting for its outcome at a later cycle, with ``apply_at`` ahead,
        sends its proposal again (same exchange id); the high answers a repeat with the
        outcome it gave, never solving or adopting twice. Over a link that loses frames a
        lost proposal or outcome then costs a cycle, not the exchange: a RELIABLE DDS
        writer repairs a loss only at its next heartbeat (3 s by default in Fast DDS), far
        beyond ``apply_at``. False: one proposal per exchange, as in Algorithm 1.
    follow_late_proposal : bool
        A proposal that reaches the high after its ``apply_at`` (a link slower than the
        lead) is not refused: its low, timed out, flies the proposed revision from
        ``apply_at``, so the high solves its CA-MPC_2 against it from its own next step
        boundary and adopts the answer (event ``late_proposal_followed``), unless it is
        busy with an exchange of its own. Only the proposal then has to beat the lead,
        not the round trip. False: refused, as any late message.
    high_acts_after_s : float
        A conflict with a lower-priority peer that this UAS has seen for this long [s]
        without a proposal or notice from that peer (it may not hear this UAS: links
        are not symmetric) is resolved by this UAS alone, against the peer's look-ahead
        with the full delta, as a timed-out low would (event ``unanswered_conflict``).
        0: never; Algorithm 1 leaves the high nothing to do until the low proposes.
    """

    uas_id: int
    priority: int
    horizon: int = 40
    dt: float = 0.1
    delta: float = 0.1
    lead_steps: int = 2
    validity_s: float = 0.5
    comm_range: float = 10.0
    odom_timeout_s: float = 0.3
    u_max: float = 5.9
    v_max: float = 2.0
    backend: LpBackend = LpBackend.HIGHS
    fallback_policy: str = "greedy"
    separation_margin: float = 0.0
    tube_margin: float = 0.0
    segment_separation: bool = False
    avoid_others: int = 0
    candidate_search: int = 0
    terminal_margin: float = 0.0
    candidate_scoring: str = "flown"
    others_weight_low: float = OTHERS_WEIGHT
    others_weight_high: float = HIGH_OTHERS_WEIGHT
    others_rule: str = "violated"
    adopt_when_clear: bool = False
    search_alone_first: bool = False
    repeat_proposal: bool = False
    follow_late_proposal: bool = False
    high_acts_after_s: float = 0.0

    @property
    def resolve_delta(self) -> float:
        """Separation the protocol detects and resolves against [m]: delta + margin."""
        return float(self.delta) + float(self.separation_margin)

    def tube_radius(self, rho: float) -> float:
        """Tube radius the CA-MPCs keep for a plan of robustness ``rho`` [m]."""
        return max(float(rho) - float(self.tube_margin), 0.0)

    def __post_init__(self) -> None:
        if int(self.uas_id) <= 0:
            raise ValueError(f"uas_id must be > 0, got {self.uas_id!r}")
        if int(self.horizon) < 1:
            raise ValueError(f"horizon must be >= 1, got {self.horizon!r}")
        if int(self.lead_steps) < 1:
            raise ValueError(f"lead_steps must be >= 1, got {self.lead_steps!r}")
        for name in ("avoid_others", "candidate_search"):
            v = getattr(self, name)
            if int(v) != v or v < 0:
                raise ValueError(f"{name} must be an int >= 0, got {v!r}")
        for name in (
            "dt",
            "delta",
            "validity_s",
            "comm_range",
            "odom_timeout_s",
            "u_max",
            "v_max",
            "others_weight_low",
            "others_weight_high",
        ):
            v = float(getattr(self, name))
            if not np.isfinite(v) or v <= 0.0:
                raise ValueError(f"{name} must be finite and > 0, got {getattr(self, name)!r}")
        for name in ("separation_margin", "tube_margin", "terminal_margin", "high_acts_after_s"):
            v = float(getattr(self, name))
            if not np.isfinite(v) or v < 0.0:
                raise ValueError(f"{name} must be finite and >= 0, got {getattr(self, name)!r}")
        if not isinstance(self.backend, LpBackend):
            object.__setattr__(self, "backend", LpBackend(self.backend))
        if self.others_rule not in OTHERS_RULES:
            raise ValueError(
                f"others_rule must be one of {OTHERS_RULES}, got {self.others_rule!r}"
            )
        if self.candidate_scoring not in CANDIDATE_SCORINGS:
            raise ValueError(
                f"candidate_scoring must be one of {CANDIDATE_SCORINGS}, "
                f"got {self.candidate_scoring!r}"
            )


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


@dataclass(frozen=True)
class Setpoint:
    """Full-state setpoint at one time: position [m], velocity [m/s], acceleration [m/s^2]."""

    t: float
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


# ----------------------------------------------------------------------- grid helpers


def grid_index(t: float, dt: float) -> int:
    """Grid step k with ``k dt <= t`` (round-off of a few ns counts as on the boundary)."""
    return int(np.floor(t / dt + _EPS_STEPS))


def on_grid(t: float, dt: float) -> int | None:
    """Grid index k if ``t = k dt`` (within 1e-6 steps), else None."""
    k = int(round(t / dt))
    return k if abs(t / dt - k) <= _EPS_STEPS else None


class PlanGrid:
    """A mission plan resampled onto the grid ``k dt`` (cubic Hermite), hover outside.

    Parameters
    ----------
    t0, dt : float
        Plan start and step [s].
    states : (K, 6) array
        Planned states [m, m/s], state i at ``t0 + i dt``.
    rho : float
        Tube radius [m] (< 0: mission not met; the tube is then taken as zero width).
    grid_dt : float
        Step of the common grid [s].
    """

    def __init__(self, t0: float, dt: float, states: np.ndarray, rho: float, grid_dt: float):
        states = np.asarray(states, dtype=float)
        if states.ndim != 2 or states.shape[1] != 6 or states.shape[0] < 2:
            raise ValueError(f"plan states must have shape (K>=2, 6), got {states.shape}")
        if not np.all(np.isfinite(states)):
            raise ValueError("plan states hold a non-finite value")
        if not np.isfinite(dt) or dt <= 0.0:
            raise ValueError(f"plan dt must be finite and > 0, got {dt!r}")
        if not np.isfinite(rho):
            raise ValueError(f"plan rho must be finite, got {rho!r}")
        self.rho = max(float(rho), 0.0)
        self.t0 = float(t0)
        self.dt = float(grid_dt)
        t = t0 + dt * np.arange(states.shape[0])
        spline = CubicHermiteSpline(t, states[:, 0:3], states[:, 3:6], axis=0)
        self.k_lo = int(np.ceil(t[0] / grid_dt - _EPS_STEPS))
        k_hi = int(np.floor(t[-1] / grid_dt + _EPS_STEPS))
        tk = np.clip(grid_dt * np.arange(self.k_lo, k_hi + 1), t[0], t[-1])
        self.states = np.hstack([spline(tk), spline(tk, 1)])

    @property
    def k_hi(self) -> int:
        """Last grid index of the plan."""
        return self.k_lo + self.states.shape[0] - 1

    def at_steps(self, ks: np.ndarray) -> np.ndarray:
        """(len(ks), 6) planned states at grid indices ``ks`` (hover before and after)."""
        return _held(self.states, self.k_lo, ks)


def _held(states: np.ndarray, k0: int, ks: np.ndarray) -> np.ndarray:
    idx = np.asarray(ks, dtype=np.int64) - k0
    out = states[np.clip(idx, 0, states.shape[0] - 1)].copy()
    out[(idx < 0) | (idx >= states.shape[0]), 3:6] = 0.0
    return out


class IntendedTrajectory:
    """The trajectory this UAS means to fly: the plan, overwritten by adopted revisions."""

    def __init__(self, plan: PlanGrid) -> None:
        self.plan = plan
        self._k0 = plan.k_lo
        self._states = plan.states.copy()
        self.revised_until = -(2**62)
        """Last grid index covered by a revision (look-aheads before it are ``REVISED``)."""

    def at_steps(self, ks: np.ndarray) -> np.ndarray:
        """(len(ks), 6) intended states at grid indices ``ks``."""
        return _held(self._states, self._k0, ks)

    def adopt(self, k_a: int, states: np.ndarray, tube_radius: float | None = None) -> None:
        """Fly ``states`` (N+1, 6) at steps ``k_a..k_a+N``, then blend back (see below).

        After the revision's last step the plan resumes through a blend of up to
        ``_BLEND_STEPS`` steps (:func:`return_blend`, within ``tube_radius`` of the plan,
        default its rho), which replaces whatever older revision was there: a jump back
        would ask the vehicle for a step of up to a tube radius, which it tracks with an
        overshoot.
        """
        n1 = states.shape[0]
        end = k_a + n1 - 1
        ks_after = np.arange(end + 1, end + 1 + _BLEND_STEPS)
        after = self.plan.at_steps(ks_after)
        limit = self.plan.rho if tube_radius is None else tube_radius
        blend = return_blend(
            states[-1], self.plan.at_steps(np.r_[end, ks_after]), self.plan.dt, limit
        )
        after[: blend.shape[0]] = blend
        lo = min(self._k0, k_a)
        hi = max(self._k0 + self._states.shape[0] - 1, ks_after[-1])
        if lo < self._k0 or hi > self._k0 + self._states.shape[0] - 1:
            self._states = self.at_steps(np.arange(lo, hi + 1))
            self._k0 = lo
        self._states[k_a - self._k0 : end + 1 - self._k0] = states
        self._states[end + 1 - self._k0 : ks_after[-1] + 1 - self._k0] = after
        self.revised_until = max(self.revised_until, end + blend.shape[0])

    def setpoint(self, t: float) -> Setpoint:
        """Exact ZOH evaluation between the grid steps around ``t``."""
        dt = self.plan.dt
        k = grid_index(t, dt)
        x0, x1 = self.at_steps(np.array([k, k + 1]))
        return zoh_setpoint(t, x0, x1, t - k * dt, dt)


def zoh_setpoint(t: float, x0: np.ndarray, x1: np.ndarray, tau: float, dt: float) -> Setpoint:
    """The setpoint ``tau`` [s] into the ZOH step from state ``x0`` to ``x1`` ((6,) each).

    The step's input is ``(v1 - v0) / dt``; ``tau`` is clipped to ``[0, dt]``.
    """
    tau = min(max(tau, 0.0), dt)
    u = (x1[3:6] - x0[3:6]) / dt
    p = x0[0:3] + x0[3:6] * tau + 0.5 * u * tau**2
    return Setpoint(t, p, x0[3:6] + u * tau, u)


def return_blend(last: np.ndarray, base: np.ndarray, dt: float, limit: float = 0.0) -> np.ndarray:
    """States that take a revision's ``last`` state (6,) back onto ``base`` (M+1, 6).

    ``base`` holds the trajectory to return to at the revision's last step and the M
    steps after it. The offset ``last - base[0]`` (position and velocity) decays to zero
    along a cubic Hermite curve over T steps, the longest T <= M along which the offset
    stays within ``max(|last_p - base_p|_inf, limit)`` [m]: the blend strays from the
    trajectory it returns to (the plan) no farther than the tube ``limit`` or the
    revision itself. Returns the (T-1, 6) states strictly between (empty: the plain
    jump, when even a short blend would stray).

    The tube comes first: a revision that ends moving fast away from the plan gets a
    short blend, whose accelerations can exceed the vehicle's (measured once in the case
    study: 16.9 m/s^2 asked, 0.46 m tracking error, the mission still met).
    """
    dp = last[0:3] - base[0, 0:3]
    dv = last[3:6] - base[0, 3:6]
    bound = max(float(np.max(np.abs(dp))), float(limit)) + 1e-9
    for t_steps in range(base.shape[0] - 1, 1, -1):
        span = t_steps * dt
        s = np.arange(1, t_steps) / t_steps
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        d00, d10 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1
        off_p = np.outer(h00, dp) + np.outer(h10 * span, dv)
        if np.max(np.abs(off_p)) > bound:
            continue
        off_v = np.outer(d00 / span, dp) + np.outer(d10, dv)
        return base[1:t_steps] + np.hstack([off_p, off_v])
    return np.empty((0, 6))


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


# ------------------------------------------------------------------------------ agent


class _GivenDecisions:
    """The policy of the segment cascade: the decisions already obtained."""

    name = "given"

    def __init__(self) -> None:
        self.decisions: np.ndarray | None = None

    def decide(self, case: ConflictCase) -> np.ndarray:
        return np.array(self.decisions, dtype=np.int64)


@dataclass
class _Pending:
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
    proposal: Proposal | None = None  # sent again with repeat_proposal


@dataclass
class _PeerView:
    la: LookAheadData
    received_at: float = 0.0

    @property
    def expires_at(self) -> float:
        # A look-ahead cut before its plan starts has a future t0: count from reception.
        return min(self.la.t0, self.received_at) + self.la.validity


@dataclass
class ProtocolStats:
    """Counters of what happened (event codes and rejected messages)."""

    counts: Counter = field(default_factory=Counter)

    def __getitem__(self, key: str) -> int:
        """Count of ``key``."""
        return self.counts[key]


class ProtocolAgent:
    """One UAS' side of the protocol (see the module docstring).

    Parameters
    ----------
    config : ProtocolConfig
        Settings.
    session : int
        32-bit number unique to this run of the UAS (upper half of every exchange id).
    campc_config : CampcConfig, optional
        CA-MPC tolerances (backend from ``config.backend``).
    """

    def __init__(
        self, config: ProtocolConfig, session: int = 0, campc_config: CampcConfig | None = None
    ) -> None:
        self.config = config
        self.model = DoubleIntegrator(dt=config.dt, u_max=config.u_max, v_max=config.v_max)
        cc = campc_config or CampcConfig()
        cc = CampcConfig(
            **{
                **cc.__dict__,
                "backend": config.backend,
                "segment_separation": bool(config.segment_separation),
                "terminal_margin": float(config.terminal_margin),
            }
        )
        # One solver per side and size: a CA-MPC pays for every further-peer row block it
        # holds, used or not (16 blocks double the solve time of 3), so a solve takes the
        # smallest that fits (:meth:`_solver`).
        ao = int(config.avoid_others)
        violated = config.others_rule == "violated"
        self._others_tiers = sorted(
            {min(ao, t) for t in _OTHERS_TIERS} | {ao} | ({0} if violated else set())
        )
        self._others_pool = None if violated else ao  # how many _others returns (None: all)
        self._campc_config = cc
        # The paper's LP with the same margins, for the candidate search (None: it scores
        # with the flown CA-MPC).
        self._scoring_config = (
            replace(cc, input_weight=0.0, input_rate_weight=0.0)
            if cc.has_input_objective and config.candidate_scoring == "lp"
            else None
        )
        self._solvers: dict[tuple[int, int, bool], CampcSolver] = {}
        self._fallback = make_policy(config.fallback_policy, self.model, seed=0)
        self._given = _GivenDecisions()
        self._cascade = (
            PlusPipeline(
                "segment-cascade",
                self._given,
                self.model,
                CampcConfig(backend=config.backend, segment_separation=True),
                max_candidates=4,
                max_repairs=2,
                joint=False,
            )
            if config.segment_separation and not config.candidate_search
            else None
        )
        self._session = int(session) & 0xFFFFFFFF
        self._counter = 0
        self.intended: IntendedTrajectory | None = None
        self._peers: dict[int, _PeerView] = {}
        self._pending: _Pending | None = None
        self._blocked: dict[int, float] = {}  # peer -> apply_at of the last exchange
        self._unanswered: dict[int, float] = {}  # lower-priority peer -> conflict seen since
        # k_a of the last CA-MPC_1 without a solution: until the next cycle only the cycle
        # tries again, not every peer look-ahead of the step (the same start, the same tube)
        self._failed_at: int | None = None
        self._seen: deque[tuple[int, int]] = deque(maxlen=4096)
        # (low, exchange id) -> the outcome sent, answered again to a repeated proposal
        self._answers: OrderedDict[tuple[int, int], Outcome] = OrderedDict()
        self._seen_set: set[tuple[int, int]] = set()
        self._sequence = 0
        self._changed_since_seq = 0
        self._odom: tuple[float, np.ndarray] | None = None
        self._intent_version = 0  # bumped whenever the intended trajectory changes
        self._checks: dict[int, tuple] = {}  # peer -> (key, _check_peers answer)
        self._window: tuple | None = None  # ((k_a, intent version), own states on the window)
        self.stats = ProtocolStats()
        self.adoptions: list[Adoption] = []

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
        for _ in range(_OTHERS_ROUNDS):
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

    # --- inputs ------------------------------------------------------------------------
    @property
    def uas_id(self) -> int:
        """Id of this UAS."""
        return int(self.config.uas_id)

    @property
    def busy(self) -> bool:
        """An exchange this UAS started awaits its outcome."""
        return self._pending is not None

    @property
    def sequence(self) -> int:
        """Sequence of the latest look-ahead built by :meth:`lookahead`."""
        return self._sequence

    def peer_lookahead(self, uas_id: int) -> LookAheadData | None:
        """The look-ahead this UAS holds of peer ``uas_id`` (None: none, or expired)."""
        view = self._peers.get(int(uas_id))
        return None if view is None else view.la

    def set_plan(self, t0: float, dt: float, states: np.ndarray, rho: float) -> Actions:
        """Adopt a mission plan (a new plan replaces the intention and any revision)."""
        self.intended = IntendedTrajectory(PlanGrid(t0, dt, states, rho, self.config.dt))
        self._intent_version += 1
        self._changed_since_seq = self._sequence + 1
        return self._events(
            ProtocolEvent(
                EventCode.PLAN_RECEIVED,
                Level.INFO,
                0,
                f"{len(states)} states from t0 {t0:.3f} s, rho {rho:.3f} m",
                float(rho),
            )
        )

    def on_odometry(self, t: float, state: np.ndarray) -> None:
        """Measured state ``[p, v]`` (6,) at time ``t`` [s, m, m/s]."""
        s = np.asarray(state, dtype=float)
        if s.shape != (6,) or not np.all(np.isfinite(s)):
            raise ValueError(f"odometry state must be a finite (6,) array, got {s!r}")
        self._odom = (float(t), s)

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
        self._peers[la.uas_id] = _PeerView(la, now)
        return Actions()

    # --- own outputs --------------------------------------------------------------------
    def lookahead(self, now: float) -> LookAheadData | None:
        """Intended look-ahead of this UAS from the grid step at or before ``now``."""
        if self.intended is None:
            return None
        cfg = self.config
        k = grid_index(now, cfg.dt)
        ks = np.arange(k, k + cfg.horizon + 1)
        self._sequence += 1
        src = Source.REVISED if self.intended.revised_until >= k else Source.PLAN
        return LookAheadData(
            self.uas_id,
            int(cfg.priority),
            self._sequence,
            src,
            k * cfg.dt,
            cfg.dt,
            self.intended.plan.rho,
            cfg.validity_s,
            self.intended.at_steps(ks),
            self.intended.plan.at_steps(ks)[:, 0:3],
        )

    def setpoint(self, t: float) -> Setpoint | None:
        """Setpoint of the intended trajectory at ``t`` (None before a plan)."""
        return None if self.intended is None else self.intended.setpoint(t)

    # --- cycle --------------------------------------------------------------------------
    def tick(self, now: float) -> Actions:
        """Expire silent peers; time out an exchange whose ``apply_at`` has come.

        With ``repeat_proposal`` an exchange still unanswered sends its proposal again.
        """
        cfg = self.config
        events = []
        for uid in sorted(self._peers):
            view = self._peers[uid]
            if view.expires_at < now:
                del self._peers[uid]
                events.append(
                    ProtocolEvent(
                        EventCode.PEER_EXPIRED,
                        Level.WARN,
                        uid,
                        f"look-ahead seq {view.la.sequence} expired at {view.expires_at:.3f} s",
                        now - view.expires_at,
                    )
                )
        out = self._events(*events)
        p = self._pending
        if p is not None and now >= p.apply_at - 1e-9:
            out = out + self._resolve_alone(now)
        elif p is not None and cfg.repeat_proposal and now - p.sent_at >= cfg.dt / 2:
            # Unanswered a cycle on: the proposal or its outcome may have been lost.
            self.stats.counts["proposal_repeated"] += 1
            out = out + Actions(proposals=(p.proposal,))
        return out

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

    def _start_state(self, k_a: int) -> np.ndarray:
        """Intended state at ``k_a``, corrected by the measured tracking error if fresh."""
        x = self.intended.at_steps(np.array([k_a]))[0]
        if self._odom is None:
            return x
        t_m, x_m = self._odom
        t_a = k_a * self.config.dt
        if t_a - t_m > self.config.odom_timeout_s or t_m > t_a:
            return x
        sp = self.intended.setpoint(t_m)
        return x + (x_m - np.concatenate([sp.position, sp.velocity]))

    def conflict_request(self, now: float, peer: int | None = None) -> DecisionRequest | None:
        """The conflict this (lower-priority) UAS resolves now, if any (step 1).

        ``peer``: the UAS whose look-ahead just arrived. Only a conflict with it can be
        new, so unless it has one the answer is None at the cost of one check (the
        others were answered on their own arrival or at the cycle); with one, every peer
        is compared as at the cycle, so the earliest conflict is still the one resolved.
        After a CA-MPC_1 without a solution a look-ahead does not start another exchange
        in the same step: its start state and tube are the ones just found wanting (a
        UAS knocked out of its tube had one failed solve per peer look-ahead, three to
        four a cycle, on a host already late); the next cycle tries again.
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
        the low does not: at 40 % frame loss one vehicle of a head-on had heard none of
        its peer's look-aheads in 16 s while the peer heard its own (session 21).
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
        xid = (self._session << 32) | (self._counter & 0xFFFFFFFF)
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
        self._pending = _Pending(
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

    # --- high side -----------------------------------------------------------------------
    def _reject(
        self,
        p: Proposal,
        why: str,
        code: EventCode = EventCode.STALE,
        current: LookAheadData | None = None,
    ) -> Actions:
        """REJECTED outcome; ``current``: this UAS' newest look-ahead, for the retry."""
        out = Outcome(
            self.uas_id,
            p.from_uas,
            p.exchange_id,
            p.apply_at,
            OutcomeCode.REJECTED,
            0.0,
            float("nan"),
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
            # when it still clears the current trajectory was tried: the 16-UAS circle
            # swap in process, paper LP, separated 3/10 seeds against 6/10.)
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
            self._peers[p.from_uas] = _PeerView(p.revised, now)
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

    # --- helpers -----------------------------------------------------------------------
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
        first. The pair repair of
        :meth:`_repair_for_segments` is not one: tried first or last, it separated
        fleets of 5-8 UAS crossing one point no more often (59 and 53 of 80 runs, against
        60 without it) and costs a cascade of Algorithm 1 runs. Label is "" when the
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

    def _adopt(self, k_a: int, states: np.ndarray) -> None:
        self.intended.adopt(k_a, states, self.config.tube_radius(self.intended.plan.rho))
        self._intent_version += 1
        self._changed_since_seq = self._sequence + 1

    def _remember(self, key: tuple[int, int]) -> None:
        if len(self._seen) == self._seen.maxlen:
            self._seen_set.discard(self._seen[0])
        self._seen.append(key)
        self._seen_set.add(key)

    def _events(self, *events: ProtocolEvent) -> Actions:
        for e in events:
            self.stats.counts[e.code.value] += 1
        return Actions(events=tuple(events))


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
