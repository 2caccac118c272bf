"""The decentralised pairwise protocol of Algorithm 1, as a per-UAS state machine (no ROS).

One :class:`ProtocolAgent` runs on every UAS. It is fed with the mission plan, peers'
look-aheads, proposals, outcomes, odometry and the current time, and answers with
:class:`Actions`: messages to send, revisions adopted, events for the record. The node
(:mod:`l2f_deconflict.nodes.ca_mpc_node`) only converts messages and keeps the clock.
The package re-exports the names its users import (``from l2f_deconflict.protocol
import ProtocolAgent``); the files below say where each part is.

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
      are ``(epoch << 32) | counter`` per sender (its epoch changes when it restarts),
      every handled id is remembered, an outcome must match the pending exchange and
      arrive before ``apply_at``.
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

Where each part lives
    ``config.py``
        :class:`ProtocolConfig`, every switch with its default (the paper's setting)
        and its validation.
    ``messages.py``
        Look-aheads, proposals, outcomes, events, adoptions, the :class:`Actions` every
        call returns, the decision request, exchange ids.
    ``grid.py``
        The common time grid, the mission plan on it (:class:`PlanGrid`), the intended
        trajectory with its adopted revisions and return blends, setpoints.
    ``outputs.py``
        The look-ahead an agent broadcasts and the setpoint it flies, from its intended
        trajectory (shared with the multi-UAS agent).
    ``peers.py``
        Peers' look-aheads on the grid, held and expired; distances to them; the further
        peers a CA-MPC keeps apart from (``avoid_others``).
    ``conflicts.py``
        Step 1: the conflict this UAS resolves (:meth:`ProtocolAgent.conflict_request`),
        and the one a high resolves alone (``high_acts_after_s``).
    ``low_side.py``
        Steps 2 and 4 on the low side: CA-MPC_1, the proposal, adopting alone, the
        outcome, the timeout.
    ``high_side.py``
        Step 3 on the high side: validation, CA-MPC_2, the outcome, late proposals,
        adoption notices.
    ``candidates.py``
        The candidate search (``candidate_search``) and the segment repair.
    ``solvers.py``
        The CA-MPCs an agent builds and solves, per side and further-peer capacity.
    ``agent.py``
        :class:`ProtocolAgent`: construction, plan, own look-ahead, the cycle tick.
    ``fleet_sim.py``
        An in-process fleet of agents in simulated time (tests and benchmarks).
"""

from l2f_deconflict.protocol.agent import ProtocolAgent, ProtocolStats
from l2f_deconflict.protocol.config import (
    CANDIDATE_SCORINGS,
    HIGH_OTHERS_WEIGHT,
    OTHERS_RULES,
    ProtocolConfig,
)
from l2f_deconflict.protocol.grid import (
    IntendedTrajectory,
    PlanGrid,
    Setpoint,
    grid_index,
    on_grid,
    return_blend,
    zoh_setpoint,
)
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
from l2f_deconflict.protocol.peers import (
    min_separation,
    peer_states,
    peer_states_tube,
    peer_window,
)

__all__ = [
    "CANDIDATE_SCORINGS",
    "HIGH_OTHERS_WEIGHT",
    "OTHERS_RULES",
    "Actions",
    "Adoption",
    "DecisionRequest",
    "EventCode",
    "IntendedTrajectory",
    "Level",
    "LookAheadData",
    "Outcome",
    "OutcomeCode",
    "PlanGrid",
    "Proposal",
    "ProtocolAgent",
    "ProtocolConfig",
    "ProtocolEvent",
    "ProtocolStats",
    "Setpoint",
    "Source",
    "exchange_id",
    "grid_index",
    "min_separation",
    "on_grid",
    "peer_states",
    "peer_states_tube",
    "peer_window",
    "return_blend",
    "zoh_setpoint",
]
