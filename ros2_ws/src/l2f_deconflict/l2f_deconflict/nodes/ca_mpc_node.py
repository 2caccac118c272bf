"""CA-MPC node: one UAS' side of Algorithm 1 over DDS, and its setpoints (namespace /uas_<id>).

The protocol itself is :class:`l2f_deconflict.protocol.ProtocolAgent` (no ROS), or with
``method: multi`` the multi-UAS method :class:`l2f_deconflict.multi.MultiAgent`
(:mod:`l2f_deconflict.nodes.agents` builds either): that one revises against every
neighbour in reach each cycle from the look-aheads alone, so the node then sends and takes
no proposals or outcomes and has no client of the conflict-resolution service (steps 1
and 3 below; step 2 never starts). This node converts messages, keeps the clock (ROS
time: ``use_sim_time`` makes it follow ``/clock``) and runs one cycle at ``rate_hz``
(10 Hz):

1. ``tick``: peers silent past their look-ahead validity expire; an exchange whose
   ``apply_at`` has come without an outcome is resolved alone.
2. As the lower-priority UAS of a conflict (checked in the cycle and also as soon as a
   look-ahead of a peer it may yield to arrives, so that a conflict costs no wait for the
   next cycle), ask the conflict-resolution service for the
   decisions d and wait at most ``service_timeout_s`` (wall clock); a missing, failed or
   late service is replaced by the local fallback policy in the same cycle (event
   ``fallback_policy``), and after a late or failed answer the next ``service_retry_s``
   use the fallback without waiting (with ``decide_onboard`` the node runs the policy
   itself instead). Then CA-MPC_1 and the ``ResolutionProposal`` (with
   ``adopt_when_clear``, a CA-MPC_1 revision of zero slack is adopted at once, as in
   Algorithm 1 where the high keeps its trajectory, and the proposal goes as a notice
   (``adopted``) that the high holds as the low's newest look-ahead and does not answer).
3. Publish ``setpoint`` (FullStateSetpoint: position, velocity and acceleration
   feed-forward of the intended trajectory now) and ``intended`` (LookAhead).

Proposals and outcomes of every UAS share two RELIABLE topics; each node answers only
what is addressed to it (high side: CA-MPC_2 and the ``ResolutionOutcome``). A proposal
built on a look-ahead older than the high's latest change is rejected with the high's
current look-ahead attached, and the low proposes again on it at once (where several UAS
yield to one, each adoption of the high makes the others' proposals stale: without the
attachment each retry would wait for the high's next broadcast look-ahead). Per adoption the
node reports ``resolution_latency`` (that exchange) and ``conflict_duration`` (from the
first of the exchanges the conflict took, rejected ones included).

Hand-over to the trajectory-broadcast node: ``intended`` (relative, so
``/uas_<id>/intended``; BEST_EFFORT, newest only) carries this UAS' complete look-ahead:
sequence number, priority, validity, source (plan or revised) and the mission plan's
tube centres. The broadcast node forwards it unchanged to the shared look-ahead topic;
while this node is silent it falls back to broadcasting the mission plan itself.
Sequence numbers are therefore this node's, which lets a higher-priority UAS tell
whether a proposal was built on its current trajectory.

Odometry (``odom``, nav_msgs/Odometry, optional): when fresh (``odom_timeout_s``), the
CA-MPC starts from the intended state corrected by the measured tracking error; the
tube is always the mission plan's. The newest sample is taken where it is used (each
cycle, each CA-MPC solve): the subscription is polled (:mod:`.polling`), because woken by
every sample (40 Hz) the executor would rebuild its wait set four times per cycle for
nothing.

Parameters: the table :data:`l2f_deconflict.nodes.ca_mpc_parameters.CA_MPC_PARAMETERS`
(``docs/parameters.md``). Its dynamic ones (``service_timeout_s``, ``service_retry_s``,
``log_info_events``) may be set on the running node and take effect at the next cycle;
setting any other is refused.

Inputs: ``plan`` (MissionPlan, latched), ``odom``, the look-ahead topic, the proposal and
outcome topics. Outputs: ``setpoint``, ``intended``, proposals, outcomes, ``/l2f/events``.
"""

from __future__ import annotations

import threading
import time

import numpy as np
from l2f_interfaces.msg import (
    Event,
    FullStateSetpoint,
    LookAhead,
    MissionPlan,
    ResolutionOutcome,
    ResolutionProposal,
)
from l2f_interfaces.srv import ResolveConflict
from nav_msgs.msg import Odometry
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.logging import LoggingSeverity

from l2f_core.params import RCLPY_PARAMETERS as RCLPY_PARAMETERS  # importable from here
from l2f_core.ros.executors import ServiceClientThread
from l2f_core.ros.fast_log import log_line
from l2f_core.ros.hosting import HostableNode
from l2f_core.ros.node_main import run_node
from l2f_core.ros.parameters import ParameterBinding
from l2f_core.ros.polling import PolledGroup, take_all, with_held
from l2f_core.ros.qos import EVENTS_QOS, LATCHED_QOS, PROTOCOL_QOS, STATE_QOS
from l2f_core.ros.readiness import PlanHeldReporter
from l2f_deconflict.case import head_on_case
from l2f_deconflict.nodes.agents import make_agent
from l2f_deconflict.nodes.ca_mpc_parameters import CA_MPC_PARAMETERS
from l2f_deconflict.nodes.conversions import (
    data_to_lookahead,
    msg_to_outcome,
    msg_to_proposal,
    outcome_to_msg,
    plan_arrays,
    proposal_to_msg,
    seconds_to_time,
    time_to_seconds,
)
from l2f_deconflict.nodes.lookahead_hub import LookAheadHub
from l2f_deconflict.protocol import (
    Actions,
    DecisionRequest,
    EventCode,
    Level,
    OutcomeCode,
    ProtocolEvent,
)
from l2f_deconflict.protocol.grid import MAX_PLAN_STEPS
from l2f_deconflict.registry import LEARNED_POLICIES, make_policy

INTENDED_TOPIC = "intended"
"""Relative topic of the hand-over to the trajectory-broadcast node."""

CONFLICT_RUN_GAP_S = 1.0
"""Exchanges with one peer this close (wall clock [s]) count as one conflict's retries."""

PARAMETERS = CA_MPC_PARAMETERS.names
"""Every parameter this node declares (besides rclpy's own, :data:`RCLPY_PARAMETERS`)."""


BEACON_PERIOD_S = 0.1
"""With ``fleet_size``, before the clock starts: how often the look-ahead is sent [s, wall]."""


def _quat_rotate(q: tuple[float, float, float, float], v: np.ndarray) -> np.ndarray:
    """Rotate ``v`` (3,) by the unit quaternion ``q = (x, y, z, w)``."""
    x, y, z, w = q
    u = np.array([x, y, z])
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def odometry_state(msg: Odometry) -> np.ndarray:
    """(6,) ``[p, v]`` in the world frame from Odometry (twist rotated from the child frame)."""
    p = msg.pose.pose.position
    o = msg.pose.pose.orientation
    t = msg.twist.twist.linear
    v = np.array([t.x, t.y, t.z], dtype=float)
    if msg.child_frame_id and msg.child_frame_id != msg.header.frame_id:
        q = (o.x, o.y, o.z, o.w)
        if not abs(float(np.linalg.norm(q)) - 1.0) <= 1e-3:  # NaN too
            raise ValueError(f"odom.pose.pose.orientation is not a unit quaternion: {q}")
        v = _quat_rotate(q, v)  # REP-105: twist is in the child frame
    return np.array([p.x, p.y, p.z, *v], dtype=float)


class CaMpcNode(HostableNode):
    """Per-UAS CA-MPC and protocol node (run in namespace ``/uas_<id>``)."""

    def __init__(self, *, lookahead_hub: LookAheadHub | None = None, **node_options) -> None:
        """Build the node.

        ``lookahead_hub``: take the peers' look-aheads from the host's hub (one
        subscription for every UAS of a process) instead of a hub of its own.
        """
        super().__init__("ca_mpc", **node_options)
        self._param_binding = ParameterBinding(self, CA_MPC_PARAMETERS)
        values = self._param_binding.values
        uas_id = values["uas_id"]
        self._exchanges = values["method"] == "pairwise"  # multi: look-aheads only
        rate = values["rate_hz"]
        self._service_timeout = values["service_timeout_s"]
        self._service_retry = values["service_retry_s"]
        self._service_wait = values["service_wait_s"]
        self._fleet_size = values["fleet_size"]
        self._peer_wait = values["peer_wait_s"]
        self._service_down_until = -np.inf  # wall clock (time.monotonic)
        self._late_future = None  # the last request that timed out, until it is answered
        self._policy = values["policy"]
        self._frame = values["frame_id"]
        self._log_info = values["log_info_events"]
        lookahead_topic = values["lookahead_topic"]
        proposal_topic = values["proposal_topic"]
        outcome_topic = values["outcome_topic"]
        self._lookahead_topic = lookahead_topic
        self._agent = make_agent(values)
        self._agent.warm_up()
        self._onboard = None  # the policy run in this node instead of the service, if any
        if values["decide_onboard"] and self._exchanges:
            name = self._policy or "greedy"
            model_path = values["lstm_model_path"]
            options = {"model_path": model_path} if model_path and name in LEARNED_POLICIES else {}
            self._onboard = make_policy(name, self._agent.model, seed=uas_id, **options)
            self._onboard.decide(head_on_case())  # the LSTM's first pass costs 12 ms
        self._uas_id = uas_id
        self.counts: dict[str, int] = {}
        # Per exchange of ours (see _try_exchange), wall clock (time.monotonic): the
        # trigger (the start of the resolution latency the events report), this node's
        # check (before it, the look-ahead waited in the host: behind other UAS' work),
        # the service's answer, the proposal sent, and the CPU time CA-MPC_1 took
        # (time.thread_time: the rest of its wall time is the wait for a core).
        self._exchange_wall: dict[int, tuple[float, float, float, float, float]] = {}
        # Per peer: (first trigger, exchanges, last trigger) of the conflict being resolved.
        self._conflict_runs: dict[int, tuple[float, int, float]] = {}

        # Everything that touches the agent runs in one mutually exclusive group (so the
        # node stays correct in a user's multi-threaded container too).
        self._group = MutuallyExclusiveCallbackGroup()
        self._setpoint_pub = self.create_publisher(FullStateSetpoint, "setpoint", STATE_QOS)
        self._intended_pub = self.create_publisher(LookAhead, INTENDED_TOPIC, STATE_QOS)
        self._proposal_pub = self.create_publisher(
            ResolutionProposal, proposal_topic, PROTOCOL_QOS
        )
        self._outcome_pub = self.create_publisher(ResolutionOutcome, outcome_topic, PROTOCOL_QOS)
        self._events = self.create_publisher(Event, values["events_topic"], EVENTS_QOS)
        self._plan_held = PlanHeldReporter(self, uas_id)
        self._plan_since: float | None = None  # wall clock (time.monotonic) of the first plan
        self._service_warned = False
        self._heard: set[int] = set()  # peers whose look-aheads arrived (fleet_size)
        self._cycled = False  # a cycle has run: the clock is going
        self._beacon_at = -np.inf  # wall clock of the last look-ahead sent before t = 0
        self._bad_odom_at = -np.inf  # wall clock of the last bad_input event for odometry
        g = self._group
        self.create_subscription(MissionPlan, "plan", self._on_plan, LATCHED_QOS, callback_group=g)
        # Polled: the newest sample is taken where it is used (_take_odometry).
        self._odom_sub = self.create_subscription(
            Odometry, "odom", self._on_odom, STATE_QOS, callback_group=PolledGroup()
        )
        hub = lookahead_hub or LookAheadHub(self, lookahead_topic, callback_group=g)
        hub.check_topic(lookahead_topic, self.get_fully_qualified_name())
        hub.add_decoded(self._on_peer_lookahead)
        hub.add_undecodable(self._on_undecodable_lookahead)
        self._hub = hub
        self._client_thread = self._client = None
        if self._exchanges:
            # Shared by every UAS: each callback also takes what is held behind its message.
            self._proposal_sub = self.create_subscription(
                ResolutionProposal,
                proposal_topic,
                self._on_proposals,
                PROTOCOL_QOS,
                callback_group=g,
            )
            self._outcome_sub = self.create_subscription(
                ResolutionOutcome,
                outcome_topic,
                self._on_outcomes,
                PROTOCOL_QOS,
                callback_group=g,
            )
            # The cycle waits for the answer (service_timeout_s): the client is spun by a
            # thread of its own, so the node runs on a single-threaded executor.
            self._client_thread = ServiceClientThread(
                self, ResolveConflict, values["resolve_service"]
            )
            self._client = self._client_thread.client
        # Wall clock: under use_sim_time the simulator holds /clock at 0 until the reports.
        self._ready_timer = self.create_timer(
            0.05,
            self._report_ready,
            callback_group=g,
            clock=Clock(clock_type=ClockType.STEADY_TIME),
        )
        self.create_timer(1.0 / rate, self._on_cycle, callback_group=g)

    def destroy_node(self) -> None:
        """Also stop the service client's thread and side node."""
        if self._client_thread is not None:
            self._client_thread.destroy()
        super().destroy_node()

    # --- inputs -------------------------------------------------------------------------
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_plan(self, msg: MissionPlan) -> None:
        try:
            t0, dt, states = plan_arrays(msg)
            ahead = (t0 - self._now()) / self._agent.config.dt
            if ahead > MAX_PLAN_STEPS:  # the hover until it starts would be held step by step
                raise ValueError(
                    f"plan.t0 {t0:.3f} s is {ahead:.3g} steps after this node's clock, more "
                    f"than {MAX_PLAN_STEPS} (stamped on another clock?)"
                )
            self._emit(self._agent.set_plan(t0, dt, states, float(msg.rho)))
            if self._plan_since is None:
                self._plan_since = time.monotonic()
            self._report_ready()
        except ValueError as exc:
            self._emit_event(
                ProtocolEvent(EventCode.BAD_INPUT, Level.WARN, 0, f"plan rejected: {exc}")
            )

    def _report_ready(self) -> None:
        """Report the plan held once the service's client and the fleet's broadcasters match.

        Without the service the first conflicts of a flight would be decided by the
        fallback: the simulator sees the server on the graph before each client has
        matched it. After ``service_wait_s`` (or with ``decide_onboard`` or ``method:
        multi``) the plan alone suffices. Without the peers (``fleet_size``) a vehicle would
        fly blind into its first conflicts: over links that lose a quarter of the frames,
        discovery between two vehicles takes about 2 s, long enough for a head-on to collide
        unresolved. It
        waits for their look-aheads themselves, not for their writers' discovery: at 40 %
        frame loss a peer's writer can be discovered long before it matches this node's
        reader, so that no look-ahead of it arrives in a whole flight. Until the clock starts
        this node therefore sends its own look-ahead every 0.1 s, so that the peers hear it
        too (no exchange starts before the first cycle). After ``peer_wait_s`` it reports
        anyway, with a ``peers_missing`` event.
        """
        if self._plan_since is None:
            return
        if self._fleet_size > 1 and not self._cycled:
            self._send_beacon()
        if self._plan_held.reported:
            if self._cycled or self._fleet_size <= 1:
                self._ready_timer.cancel()
            return
        waited = time.monotonic() - self._plan_since
        asks = self._client is not None and self._onboard is None  # waits for the service
        if asks and not self._client.service_is_ready():
            if waited < self._service_wait:
                return
            if not self._service_warned:
                self._service_warned = True
                self.get_logger().warning(
                    f"reporting the plan held after {waited:.1f} s without the conflict-"
                    f"resolution service {self._client.srv_name}: the fallback decides "
                    "until it is matched"
                )
        heard = len(self._heard) + 1  # this UAS included
        if heard < self._fleet_size:
            if waited < self._peer_wait:
                return
            self._emit_event(
                ProtocolEvent(
                    EventCode.PEERS_MISSING,
                    Level.WARN,
                    0,
                    f"reporting the plan held after {waited:.1f} s with look-aheads heard "
                    f"from {heard} of {self._fleet_size} UAS (this one included)",
                    float(heard),
                )
            )
        self._plan_held.report()

    def _send_beacon(self) -> None:
        """Before the clock starts: this UAS' look-ahead, for the peers' ``fleet_size``."""
        now = time.monotonic()
        if now - self._beacon_at < BEACON_PERIOD_S:
            return
        self._beacon_at = now
        la = self._agent.lookahead(self._now())
        if la is not None:
            stamp = self.get_clock().now().to_msg()
            self._intended_pub.publish(data_to_lookahead(la, self._frame, stamp))

    def _take_odometry(self) -> None:
        """Hand the agent the newest odometry sample, if one came since the last take."""
        taken = take_all(self._odom_sub)
        if taken:
            self._on_odom(taken[-1][0])

    def _on_odom(self, msg: Odometry) -> None:
        try:
            t = time_to_seconds(msg.header.stamp, "odom.header.stamp")
            self._agent.on_odometry(t, odometry_state(msg))
        except ValueError as exc:
            self._count("bad_odom")
            # An event (for the bag) at most every 5 s: a bad stream is 40 a second.
            if time.monotonic() - self._bad_odom_at >= 5.0:
                self._bad_odom_at = time.monotonic()
                n = self.counts["bad_odom"]
                self._emit_event(
                    ProtocolEvent(
                        EventCode.BAD_INPUT,
                        Level.WARN,
                        0,
                        f"odometry rejected ({n} so far): {exc}",
                    )
                )

    def _on_peer_lookahead(self, msg: LookAhead, data, error: str, received: float) -> None:
        """A peer's look-ahead, decoded (``data``) or not (``error`` says why).

        ``received``: when the hub took it (``time.monotonic()``), the latency's start.
        """
        if msg.uas_id == self._uas_id:
            return
        if data is None:
            self._emit_event(ProtocolEvent(EventCode.BAD_INPUT, Level.WARN, msg.uas_id, error))
            return
        self._heard.add(msg.uas_id)
        now = self._now()
        self._emit(self._agent.on_lookahead(data, now))
        if (
            self._cycled
            and self._exchanges
            and (
                msg.priority > self._agent.config.priority
                or (msg.priority == self._agent.config.priority and msg.uas_id > self._uas_id)
            )
        ):
            self._try_exchange(now, received, msg.uas_id)  # a peer we may yield to: react now

    def _on_undecodable_lookahead(self, error: str) -> None:
        self._emit_event(ProtocolEvent(EventCode.BAD_INPUT, Level.WARN, 0, error))

    def _on_proposals(self, msg: ResolutionProposal) -> None:
        for m in with_held(self._proposal_sub, msg):
            self._on_proposal(m)

    def _on_outcomes(self, msg: ResolutionOutcome) -> None:
        for m in with_held(self._outcome_sub, msg):
            self._on_outcome(m)

    def _on_proposal(self, msg: ResolutionProposal) -> None:
        if msg.to_uas != self._uas_id:
            return  # shared topic: not ours (counted by the agent only when addressed)
        try:
            proposal = msg_to_proposal(msg)
        except ValueError as exc:
            self._emit_event(
                ProtocolEvent(
                    EventCode.BAD_INPUT, Level.WARN, msg.from_uas, f"proposal rejected: {exc}"
                )
            )
            return
        self._take_odometry()  # the high's CA-MPC_2 starts from it
        self._emit(self._agent.on_proposal(proposal, self._now()))

    def _on_outcome(self, msg: ResolutionOutcome) -> None:
        if msg.to_uas != self._uas_id:
            return
        try:
            outcome = msg_to_outcome(msg)
        except ValueError as exc:
            self._emit_event(
                ProtocolEvent(
                    EventCode.BAD_INPUT, Level.WARN, msg.from_uas, f"outcome rejected: {exc}"
                )
            )
            return
        received = time.monotonic()
        now = self._now()
        self._emit(self._agent.on_outcome(outcome, now))
        if outcome.outcome == OutcomeCode.REJECTED and outcome.revised is not None:
            self._try_exchange(now, received, outcome.from_uas)  # on its newest look-ahead

    # --- cycle --------------------------------------------------------------------------
    def _on_cycle(self) -> None:
        self._apply_parameter_changes()
        self._cycled = True
        # The latency of a conflict this cycle reveals starts when the host began the cycles
        # of this clock time, not when this UAS' turn came after its host's other UAS.
        started = self._hub.cycle_began(self.get_clock().now().nanoseconds, time.monotonic())
        self._take_odometry()
        now = self._now()
        self._emit(self._agent.tick(now))
        if self._exchanges:
            self._try_exchange(now, started)
        stamp = self.get_clock().now().to_msg()
        sp = self._agent.setpoint(now)
        if sp is not None:
            msg = FullStateSetpoint()
            msg.header.stamp = stamp
            msg.header.frame_id = self._frame
            msg.position.x, msg.position.y, msg.position.z = (float(v) for v in sp.position)
            msg.velocity.x, msg.velocity.y, msg.velocity.z = (float(v) for v in sp.velocity)
            msg.acceleration.x, msg.acceleration.y, msg.acceleration.z = (
                float(v) for v in sp.acceleration
            )
            self._setpoint_pub.publish(msg)
        la = self._agent.lookahead(now)
        if la is not None:
            self._intended_pub.publish(data_to_lookahead(la, self._frame, stamp))

    def _apply_parameter_changes(self) -> None:
        """Dynamic parameters set since the last cycle (``ros2 param set``) take effect now."""
        changes = self._param_binding.take_changes()
        if not changes:
            return
        self._service_timeout = changes.get("service_timeout_s", self._service_timeout)
        self._service_retry = changes.get("service_retry_s", self._service_retry)
        self._log_info = changes.get("log_info_events", self._log_info)
        text = ", ".join(f"{k} = {v!r}" for k, v in sorted(changes.items()))
        self.get_logger().info(f"parameters applied: {text}")

    def _try_exchange(self, now: float, trigger_wall: float, peer: int | None = None) -> None:
        """Start an exchange if this UAS must yield in a conflict (steps 1-2).

        ``trigger_wall`` (time.monotonic) is the latency's start: when the hub took the
        look-ahead that revealed the conflict (of ``peer``), or the cycle's start when
        time moved the conflict into the window.
        """
        checked = time.monotonic()
        request = self._agent.conflict_request(now, peer)
        if request is None and peer is None:
            request = self._agent.unanswered_request(now)  # as the high (high_acts_after_s)
        if request is not None:
            decide = self._ask_service if self._onboard is None else self._decide_onboard
            decisions, policy, why = decide(request)
            self._take_odometry()  # CA-MPC_1 starts from the newest
            answered, cpu = time.monotonic(), time.thread_time()
            actions = self._agent.begin_exchange(request, decisions, policy, now, why)
            proposed, cpu = time.monotonic(), time.thread_time() - cpu
            # A proposal, or with adopt_when_clear an adoption and its notice (one exchange).
            started = {(p.exchange_id, p.to_uas) for p in actions.proposals}
            started |= {(a.exchange_id, a.peer) for a in actions.adoptions}
            for xid, peer in started:
                self._exchange_wall[xid] = (trigger_wall, checked, answered, proposed, cpu)
                first, n, last = self._conflict_runs.get(peer, (trigger_wall, 0, -np.inf))
                if trigger_wall - last > CONFLICT_RUN_GAP_S:
                    first, n = trigger_wall, 0
                self._conflict_runs[peer] = (first, n + 1, trigger_wall)
            self._emit(actions)

    def _decide_onboard(self, request: DecisionRequest):
        """(decisions or None, policy name, why not) from this node's own policy."""
        try:
            return np.asarray(self._onboard.decide(request.case)), self._onboard.name, ""
        except Exception as exc:  # noqa: BLE001 - a failing policy falls back, as the server's
            return None, "", f"onboard policy {self._onboard.name} failed: {exc}"

    def _ask_service(self, request: DecisionRequest):
        """(decisions or None, policy name, why not) within ``service_timeout_s``."""
        if not self._client.service_is_ready():
            return None, "", "conflict-resolution service unavailable"
        wait = self._service_down_until - time.monotonic()
        if wait > 0.0:
            return None, "", f"service late or failed recently (asked again in {wait:.2f} s)"
        stamp = self.get_clock().now().to_msg()
        srv = ResolveConflict.Request()
        srv.low = data_to_lookahead(request.low, self._frame, stamp)
        srv.high = data_to_lookahead(request.high, self._frame, stamp)
        srv.delta = self._agent.config.resolve_delta
        srv.policy = self._policy
        if self._late_future is not None:  # never answered: drop it (one pending at most)
            self._client.remove_pending_request(self._late_future)
            self._late_future = None
        done = threading.Event()
        future = self._client.call_async(srv)
        future.add_done_callback(lambda _f: done.set())
        if not done.wait(self._service_timeout):
            # Several UAS meeting a conflict at once queue at the one server: an answer
            # that comes late shows it busy, and the next conflict asks it again.
            self._late_future = future
            self._service_down_until = time.monotonic() + self._service_retry
            future.add_done_callback(self._on_late_answer)
            return None, "", f"no answer within {self._service_timeout:.3f} s"
        response = future.result()
        if response is None or not response.success:
            self._service_down_until = time.monotonic() + self._service_retry
            return None, "", f"service failed: {'' if response is None else response.message}"
        return np.array(list(response.decisions), dtype=np.int64), response.policy, ""

    def _on_late_answer(self, future) -> None:
        # Runs on the client's thread; plain attribute stores only.
        if future is self._late_future:
            self._late_future = None
            response = future.result()
            if response is not None and response.success:
                self._service_down_until = -np.inf

    # --- outputs ------------------------------------------------------------------------
    def _emit(self, actions: Actions) -> None:
        for a in actions.adoptions:
            marks = self._exchange_wall.pop(a.exchange_id, None)
            run = self._conflict_runs.pop(a.peer, None) if a.role == "low" else None
            if run is not None:
                duration = time.monotonic() - run[0]
                actions = actions + Actions(
                    events=(
                        ProtocolEvent(
                            EventCode.CONFLICT_DURATION,
                            Level.INFO,
                            a.peer,
                            f"{duration * 1e3:.1f} ms over {run[1]} exchange(s), ended by "
                            f"{a.exchange_id:#x}" + (" (timed out)" if a.timed_out else ""),
                            duration,
                        ),
                    )
                )
            if a.role == "low" and marks is not None and not a.timed_out:
                start, checked, answered, proposed, cpu = marks
                end = time.monotonic()
                latency = end - start
                actions = actions + Actions(
                    events=(
                        ProtocolEvent(
                            EventCode.RESOLUTION_LATENCY,
                            Level.INFO,
                            a.peer,
                            f"exchange {a.exchange_id:#x}: {latency * 1e3:.1f} ms from the "
                            "look-ahead or cycle that revealed the conflict to the adopted "
                            f"revision (held in the host {(checked - start) * 1e3:.1f} ms, "
                            f"decisions {(answered - checked) * 1e3:.1f} ms, CA-MPC_1 "
                            f"{(proposed - answered) * 1e3:.1f} ms of which CPU {cpu * 1e3:.1f} "
                            f"ms, peer's answer "
                            f"{(end - proposed) * 1e3:.1f} ms)",
                            latency,
                        ),
                    )
                )
        stamp = self.get_clock().now().to_msg()
        for p in actions.proposals:
            self._proposal_pub.publish(proposal_to_msg(p, self._frame, stamp))
        for o in actions.outcomes:
            self._outcome_pub.publish(outcome_to_msg(o, self._frame, stamp))
        for e in actions.events:
            self._emit_event(e)

    def _count(self, code: str) -> None:
        self.counts[code] = self.counts.get(code, 0) + 1

    def _emit_event(self, e: ProtocolEvent) -> None:
        self._count(e.code.value)
        msg = Event(
            uas_id=self._uas_id,
            peer_id=int(e.peer),
            level=int(e.level),
            code=e.code.value,
            detail=e.detail,
            value=float(e.value),
        )
        msg.header.stamp = seconds_to_time(self._now())
        msg.header.frame_id = self._frame
        self._events.publish(msg)
        text = f"{e.code.value} (peer {e.peer}): {e.detail} [count {self.counts[e.code.value]}]"
        if e.level >= Level.WARN or self._log_info:
            severity = LoggingSeverity.WARN if e.level >= Level.WARN else LoggingSeverity.INFO
            log_line(self.get_logger(), severity, text, "_emit_event", __file__)


def main(args=None) -> None:
    """Run the node until shutdown."""
    run_node(CaMpcNode, args)


if __name__ == "__main__":
    main()
