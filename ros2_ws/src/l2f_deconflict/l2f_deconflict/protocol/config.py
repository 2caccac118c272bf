"""Settings of one UAS' protocol agent (:class:`ProtocolConfig`) and their validation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from l2f_deconflict.campc import OTHERS_WEIGHT, LpBackend

CANDIDATE_SCORINGS = ("flown", "lp")
"""Values of :attr:`ProtocolConfig.candidate_scoring`."""
OTHERS_RULES = ("nearest", "violated")
"""Values of :attr:`ProtocolConfig.others_rule`."""
HIGH_OTHERS_WEIGHT = 0.3
"""Default :attr:`ProtocolConfig.others_weight_high`.

Weighed as much as the pair's (1), the further peers' slacks outvote the pair's in the
high's CA-MPC_2, the exchange's last solve. In process with 16 further peers under
``others_rule`` "nearest" (``benchmarks/bench_protocol.py --multi-shipped`` and
``--scenario circle_swap --set n=24``), 0.3 here and 1 in CA-MPC_1 separate fleets of
6/8/10 UAS converging on one point in 18/7/8 of 20 runs against 16/7/0 with 1 on both
sides, and the 24-UAS circle swap in 18 of 20 either way (lowest separation 0.055 m
against 0.004 m); 0.3 on both sides separates the converging fleets best (20/17/11) but
the circle swap in only 13 of 20."""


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
        revises into one conflict after the other.
    candidate_search : int
        When CA-MPC_1 with the policy's decisions leaves slack, or separates the pair but
        comes within ``resolve_delta`` of a further peer of its pool (``avoid_others``:
        a revision clear of its pair only would bring the next conflict; searching there
        too, 10 UAS converging on one point in process separate in 74 of 80 runs against
        70 with 5 % fewer LP solves, and in 35 of 40 against 30 without
        ``adopt_when_clear``), the low also tries up to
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
        revision other than the one proposed, and 8 UAS converging on one point separate
        in 3 of 10 runs against 6 of 10 (``benchmarks/bench_protocol.py
        --candidate-scoring lp|flown``).
    others_weight_low, others_weight_high : float
        With ``avoid_others``, the objective weight of a metre of slack against a further
        peer relative to one against the conflict's peer
        (:attr:`CampcConfig.others_weight`), in the low's CA-MPC_1 and in the high's
        CA-MPC_2 (also where the candidate search emulates them). Default 1 and
        :data:`HIGH_OTHERS_WEIGHT`: CA-MPC_1 may leave the pair slack that CA-MPC_2 then
        takes, CA-MPC_2 is the pair's last solve.
    others_rule : str
        Which further peers a CA-MPC keeps apart from (with ``avoid_others``).
        ``"nearest"``: the ``avoid_others`` nearest whose look-ahead comes
        within ``2 resolve_delta`` of this UAS' trajectory in the window, in every solve.
        ``"violated"`` (default): constraint generation. The CA-MPC first solves for the
        pair alone (the paper's), then adds every live further peer its revision comes
        within ``resolve_delta`` of and solves again: at most three solves
        (:data:`~l2f_deconflict.protocol.solvers.OTHERS_ROUNDS`) and ``avoid_others``
        peers. A further peer the revision keeps clear of costs no row block and no slack,
        so the faces greedy picks for peers that never come near cannot outvote the
        pair's. With 16, in process (``benchmarks/bench_protocol.py --others-rule``):
        fleets of 6/8/10 UAS converging on one point separate in 20/20/17 of 20 runs
        against 18/7/8 with "nearest", the 24-UAS circle swap in 20 of 20 against 18.
    adopt_when_clear : bool
        Where CA-MPC_1 separates the pair alone (zero slack: Algorithm 1 then leaves the
        high's trajectory as it is; with ``candidate_search``, after the search for a
        revision also clear of the further peers), the low adopts its revision at once
        and sends the proposal as a notice (``Proposal.adopted``: d, revision, slack, no
        answer expected), which the high holds as the low's newest look-ahead (event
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
        trip). In process (``benchmarks/bench_protocol.py --search-alone-first on|off``),
        the case study: 3.5 LP solves an exchange against 7.0, 20 of 20 runs separated
        either way; but 8 and 10 UAS converging on one point separate in 37 and 33 of 40
        runs against 40 and 34, with more LP solves (the low spends its tube on one
        conflict alone and has none left for the next), so the shipped case study and
        2-UAS scenarios set it, the circle swap does not. False: the policy's decisions'
        emulated exchange first.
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
