"""Trajectory-broadcast node: publishes this UAS' look-ahead, hears its peers, finds conflicts.

Two modes, chosen every cycle (10 Hz):

* Relay (a ``ca_mpc_node`` runs in the same namespace): the CA-MPC node hands over its
  intended look-ahead on ``intended`` (``/uas_<id>/intended``, BEST_EFFORT, newest only;
  see :mod:`l2f_deconflict.nodes.ca_mpc_node`). While one arrived within
  ``intended_timeout_s``, the newest is forwarded unchanged (its sequence, priority,
  validity, source and tube centres are the CA-MPC node's) to the shared look-ahead
  topic as soon as it arrives, and conflict handling is left to the CA-MPC node, which
  runs the protocol (peers' look-aheads are then not handed to this node, and a hub of
  its own does not even decode them; after a switch to monitor mode the peer table fills
  within one broadcast period).
* Monitor (no CA-MPC node, or it went silent): it cuts the next N steps of the mission
  plan, publishes them on the shared look-ahead topic, drops peers whose look-ahead
  expired, and checks every peer in communication range for a conflict (Definition 1).
  For a conflict with a peer it yields to (the priority rule of
  :func:`l2f_deconflict.lookahead.yields_to`) it asks the conflict-resolution service for
  decisions and reports them on the events topic (nothing is flown differently).
"""

from __future__ import annotations

import numpy as np
from l2f_interfaces.msg import Event, LookAhead, MissionPlan
from l2f_interfaces.srv import ResolveConflict
from rclpy.logging import LoggingSeverity

from l2f_core.geometry import separation_inf
from l2f_core.ros.fast_log import log_line
from l2f_core.ros.hosting import HostableNode
from l2f_core.ros.node_main import run_node
from l2f_core.ros.parameters import ParameterBinding
from l2f_core.ros.qos import EVENTS_QOS, LATCHED_QOS, LOOKAHEAD_QOS, STATE_QOS
from l2f_core.ros.readiness import PlanHeldReporter
from l2f_deconflict.lookahead import PeerRecord, PeerTable, Window, cut_window, resample
from l2f_deconflict.lookahead import yields_to as lower_priority
from l2f_deconflict.nodes.broadcast_parameters import BROADCAST_PARAMETERS
from l2f_deconflict.nodes.conversions import (
    lookahead_to_data,
    make_lookahead,
    plan_arrays,
    seconds_to_time,
)
from l2f_deconflict.nodes.lookahead_hub import LookAheadHub

INTENDED_TOPIC = "intended"
"""Relative topic of the CA-MPC node's hand-over (same name in ca_mpc_node)."""


class TrajectoryBroadcastNode(HostableNode):
    """Per-UAS look-ahead broadcaster and conflict detector (run in namespace ``/uas_<id>``)."""

    def __init__(self, *, lookahead_hub: LookAheadHub | None = None, **node_options) -> None:
        """Build the node.

        ``lookahead_hub``: hear the peers through the host's hub (one subscription for
        every UAS of a process) instead of a hub of its own.
        """
        super().__init__("trajectory_broadcast", **node_options)
        values = ParameterBinding(self, BROADCAST_PARAMETERS).values
        self._uas_id = values["uas_id"]
        self._priority = values["priority"]
        self._horizon = values["horizon_steps"]
        rate = values["rate_hz"]
        self._validity = values["validity_s"]
        self._delta = values["delta"]
        self._range = values["comm_range"]
        self._frame = values["frame_id"]
        lookahead_topic = values["lookahead_topic"]
        events_topic = values["events_topic"]
        service = values["resolve_service"]
        self._intended_timeout = values["intended_timeout_s"]
        self._intended: tuple[float, LookAhead] | None = None

        self._plan: tuple[float, float, np.ndarray, float] | None = None
        self._sequence = 0
        self._peers = PeerTable()
        self._pending: set[int] = set()
        self._last: Window | None = None

        self._pub = self.create_publisher(LookAhead, lookahead_topic, LOOKAHEAD_QOS)
        self._events = self.create_publisher(Event, events_topic, EVENTS_QOS)
        self._plan_held = PlanHeldReporter(self, self._uas_id)
        self.create_subscription(MissionPlan, "plan", self._on_plan, LATCHED_QOS)
        self.create_subscription(LookAhead, INTENDED_TOPIC, self._on_intended, STATE_QOS)
        # Messages only, in monitor mode only: in relay mode peers are the CA-MPC node's
        # business (a hub of this node's own then does not even deserialise them).
        hub = lookahead_hub or LookAheadHub(self, lookahead_topic)
        hub.check_topic(lookahead_topic, self.get_fully_qualified_name())
        hub.add_message(self._on_lookahead, wanted=lambda: not self._relaying())
        self._client = self.create_client(ResolveConflict, service)
        self.create_timer(1.0 / rate, self._on_cycle)

    # --- inputs -------------------------------------------------------------------------
    def _on_plan(self, msg: MissionPlan) -> None:
        try:
            t0, dt, states = plan_arrays(msg)
        except ValueError as exc:
            self._event(Event.LEVEL_WARN, "bad_input", f"plan rejected: {exc}")
            return
        self._plan = (t0, dt, states, float(msg.rho))
        self._plan_held.report()
        self.get_logger().info(f"plan received: {states.shape[0]} states, rho {msg.rho:.3f} m")

    def _on_intended(self, msg: LookAhead) -> None:
        if msg.uas_id != self._uas_id:
            self._event(
                Event.LEVEL_WARN,
                "bad_input",
                f"intended look-ahead of uas {msg.uas_id} in the namespace of uas {self._uas_id}",
            )
            return
        try:
            lookahead_to_data(msg, "intended")  # a malformed one is not passed on to the fleet
        except ValueError as exc:
            self._event(Event.LEVEL_WARN, "bad_input", f"intended look-ahead dropped: {exc}")
            return
        self._intended = (self._now(), msg)
        self._pub.publish(msg)  # forwarded at once: no extra cycle of delay

    def _relaying(self) -> bool:
        return (
            self._intended is not None
            and self._now() - self._intended[0] <= self._intended_timeout
        )

    def _on_lookahead(self, msg: LookAhead) -> None:
        if msg.uas_id == self._uas_id:
            return
        try:
            la = lookahead_to_data(msg, f"lookahead[uas {msg.uas_id}]")
        except ValueError as exc:
            self._event(Event.LEVEL_WARN, "bad_input", str(exc), peer=msg.uas_id)
            return
        self._peers.update(
            la.uas_id,
            PeerRecord(
                window=Window(t0=la.t0, dt=la.dt, states=la.states, first_step=0),
                priority=la.priority,
                rho=la.rho,
                sequence=la.sequence,
                expires_at=la.t0 + la.validity,
            ),
        )

    # --- cycle --------------------------------------------------------------------------
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_cycle(self) -> None:
        now = self._now()
        if self._relaying():
            return  # relay mode: forwarded on arrival, the CA-MPC node runs the protocol
        if self._plan is None:
            return
        t0, dt, states, rho = self._plan
        window = cut_window(states, t0, dt, now, self._horizon)
        self._last = window
        self._sequence += 1
        self._pub.publish(
            make_lookahead(
                uas_id=self._uas_id,
                priority=self._priority,
                sequence=self._sequence,
                source=LookAhead.SOURCE_PLAN,
                t0=window.t0,
                dt=dt,
                rho=rho,
                validity=self._validity,
                states=window.states,
                tube_centers=None,
                frame_id=self._frame,
                stamp=self.get_clock().now().to_msg(),
            )
        )
        for peer in self._peers.expire(now):
            self._event(Event.LEVEL_WARN, "peer_expired", "look-ahead expired", peer=peer)
        for peer_id, record in self._peers.items():
            self._check_peer(window, rho, peer_id, record)

    def _check_peer(self, mine: Window, rho: float, peer_id: int, record: PeerRecord) -> None:
        theirs = resample(record.window, mine.t0, mine.dt, self._horizon)
        gap = separation_inf(mine.states[:, 0:3], theirs[:, 0:3])
        if gap[0] > self._range or np.min(gap) >= self._delta:
            return
        if not lower_priority(self._priority, self._uas_id, record.priority, peer_id):
            return  # the peer yields: it starts the exchange
        if peer_id in self._pending or not self._client.service_is_ready():
            return
        request = ResolveConflict.Request()
        stamp = self.get_clock().now().to_msg()
        common = dict(
            t0=mine.t0,
            dt=mine.dt,
            validity=self._validity,
            frame_id=self._frame,
            stamp=stamp,
            tube_centers=None,
            source=LookAhead.SOURCE_PLAN,
        )
        request.low = make_lookahead(
            uas_id=self._uas_id,
            priority=self._priority,
            sequence=self._sequence,
            rho=rho,
            states=mine.states,
            **common,
        )
        request.high = make_lookahead(
            uas_id=peer_id,
            priority=record.priority,
            sequence=record.sequence,
            rho=record.rho,
            states=theirs,
            **common,
        )
        request.delta = self._delta
        self._pending.add(peer_id)
        future = self._client.call_async(request)
        min_gap = float(np.min(gap))
        future.add_done_callback(lambda f: self._on_decisions(f, peer_id, min_gap))
        self._event(
            Event.LEVEL_INFO,
            "conflict_detected",
            f"first conflict step {int(np.argmax(gap < self._delta))}",
            peer=peer_id,
            value=min_gap,
        )

    def _on_decisions(self, future, peer_id: int, min_gap: float) -> None:
        self._pending.discard(peer_id)
        response = future.result()
        if response is None or not response.success:
            why = "no response" if response is None else response.message
            self._event(Event.LEVEL_WARN, "resolution_failed", why, peer=peer_id)
            return
        decisions = ",".join(str(d) for d in response.decisions)
        self._event(
            Event.LEVEL_INFO,
            "decisions",
            f"policy={response.policy} decisions={decisions}",
            peer=peer_id,
            value=response.compute_time_s,
        )

    def _event(
        self, level: int, code: str, detail: str, peer: int = 0, value: float = 0.0
    ) -> None:
        msg = Event(
            uas_id=self._uas_id,
            peer_id=peer,
            level=level,
            code=code,
            detail=detail,
            value=float(value),
        )
        msg.header.stamp = seconds_to_time(self._now())
        msg.header.frame_id = self._frame
        self._events.publish(msg)
        severity = LoggingSeverity.WARN if level >= Event.LEVEL_WARN else LoggingSeverity.INFO
        text = f"{code} (peer {peer}): {detail}"
        log_line(self.get_logger(), severity, text, "_event", __file__)


def main(args=None) -> None:
    """Run the node until shutdown."""
    run_node(TrajectoryBroadcastNode, args)


if __name__ == "__main__":
    main()
