"""The agent of one UAS: :class:`ProtocolAgent`, its state and its cycle (no ROS).

It is fed with the mission plan, peers' look-aheads, proposals, outcomes, odometry and
the current time, and answers with :class:`~l2f_deconflict.protocol.messages.Actions`.
The parts of Algorithm 1 live in the mixins it combines: conflict detection
(:mod:`~l2f_deconflict.protocol.conflicts`), the low's and the high's steps
(:mod:`~l2f_deconflict.protocol.low_side`, :mod:`~l2f_deconflict.protocol.high_side`),
the candidate search (:mod:`~l2f_deconflict.protocol.candidates`), the peers it holds
(:mod:`~l2f_deconflict.protocol.peers`) and its CA-MPCs
(:mod:`~l2f_deconflict.protocol.solvers`). This module holds what they share: the
construction, the plan and intended trajectory, the own look-ahead, the cycle tick and
the bookkeeping of events and handled ids.
"""

from __future__ import annotations

from collections import Counter, OrderedDict, deque
from dataclasses import dataclass, field, replace

import numpy as np

from l2f_core.model import DoubleIntegrator
from l2f_deconflict.campc import CampcConfig, CampcSolver
from l2f_deconflict.pipelines import PlusPipeline
from l2f_deconflict.protocol.candidates import CandidateSearch, GivenDecisions
from l2f_deconflict.protocol.config import ProtocolConfig
from l2f_deconflict.protocol.conflicts import ConflictDetection
from l2f_deconflict.protocol.grid import IntendedTrajectory, PlanGrid
from l2f_deconflict.protocol.high_side import HighSide
from l2f_deconflict.protocol.low_side import LowSide, PendingExchange
from l2f_deconflict.protocol.messages import (
    Actions,
    Adoption,
    EventCode,
    Level,
    Outcome,
    ProtocolEvent,
)
from l2f_deconflict.protocol.outputs import IntendedOutputs
from l2f_deconflict.protocol.peers import PeerTracking, PeerView
from l2f_deconflict.protocol.solvers import OTHERS_TIERS, AgentSolvers
from l2f_deconflict.registry import make_policy


@dataclass
class ProtocolStats:
    """Counters of what happened (event codes and rejected messages)."""

    counts: Counter = field(default_factory=Counter)

    def __getitem__(self, key: str) -> int:
        """Count of ``key``."""
        return self.counts[key]


class ProtocolAgent(
    LowSide,
    HighSide,
    CandidateSearch,
    ConflictDetection,
    PeerTracking,
    IntendedOutputs,
    AgentSolvers,
):
    """One UAS' side of the protocol (Algorithm 1; :mod:`l2f_deconflict.protocol`).

    Parameters
    ----------
    config : ProtocolConfig
        Settings.
    epoch : int
        This UAS' restart counter, 32 bits: a number that differs from one start of the
        UAS to the next (the CA-MPC node derives it from its start time). It is the upper
        half of every exchange id (:func:`~l2f_deconflict.protocol.messages.exchange_id`),
        so a restarted UAS never reuses an id its peers remember.
    campc_config : CampcConfig, optional
        CA-MPC tolerances (backend from ``config.backend``).
    """

    def __init__(
        self, config: ProtocolConfig, epoch: int = 0, campc_config: CampcConfig | None = None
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
        # One solver per side and further-peer capacity (:mod:`.solvers`, :meth:`_solver`).
        ao = int(config.avoid_others)
        violated = config.others_rule == "violated"
        self._others_tiers = sorted(
            {min(ao, t) for t in OTHERS_TIERS} | {ao} | ({0} if violated else set())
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
        self._given = GivenDecisions()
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
        self._epoch = int(epoch) & 0xFFFFFFFF
        self._counter = 0
        self.intended: IntendedTrajectory | None = None
        self._peers: dict[int, PeerView] = {}
        self._pending: PendingExchange | None = None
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

    # --- own outputs --------------------------------------------------------------------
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
