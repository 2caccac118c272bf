"""One subscription to the shared look-ahead topic for all the UAS nodes of one process.

Every UAS hears every other UAS' look-ahead at 10 Hz: with one subscription per node, a
fleet of n UAS delivers ``n (n - 1)`` look-aheads per broadcast period to each node kind,
and a process hosting k UAS pays k deliveries (wake-up, take, decode) for each message.
A host of several UAS (``l2f_sim``'s ``uas_host --uas-ids``) instead gives its CA-MPC and
trajectory-broadcast nodes one :class:`LookAheadHub`: the process takes each message
once, deserialises it and converts it to arrays once (read-only, shared by every
handler), and hands it to every node in turn, in the executor thread that runs those
nodes' callbacks anyway. A node started alone builds a hub of its own, so both ways
share one code path.

No UAS is starved: rclpy's executor takes one message per subscription per wait, and a
host of the low halves of a fleet's pairs (it solves most CA-MPCs) waits less often than
the topic brings messages (10 n a second). A hub that took only what rclpy delivered would
read the oldest message of its reader's history while the history dropped the rest,
unevenly: in a trace of every node's receptions in a 16-UAS circle swap, the host of UAS 1-8
took as few as 17 of the ~60 look-aheads a peer sent in a flight (the other host 54-61), and
UAS 2 started no exchange with UAS 3 and flew into it. So each callback takes every
message held (:func:`~l2f_core.ros.polling.with_held`)
into a table of the newest look-ahead of each UAS (each UAS' look-aheads come from one
writer, in order, and a node keeps only the last it receives anyway), and hands on one:
the UAS waiting longest, with its newest look-ahead. A guard condition asks for the next
callback while any waits. One per callback keeps the pace rclpy sets: handing several on
in one callback (all of them, as many as fit a 5 ms budget, or one batch per node) holds
16- and 24-UAS hosts' cycles back, with the exchanges they start. Under rclpy's
events executor (``L2F_EXECUTOR=events``), which has no guard conditions, each callback
hands on every UAS waiting: that executor runs a callback per message anyway.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from l2f_interfaces.msg import LookAhead
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from l2f_core.ros.executors import executor_kind
from l2f_core.ros.polling import with_held
from l2f_core.ros.qos import LOOKAHEAD_QOS
from l2f_deconflict.nodes.conversions import lookahead_name, lookahead_to_data


class LookAheadHub:
    """The shared look-ahead topic, subscribed once on ``node``, fanned out to handlers.

    Parameters
    ----------
    node : Node
        The node that owns the subscription (spun by the same executor as the handlers'
        nodes).
    topic : str
        The shared look-ahead topic.
    callback_group : CallbackGroup, optional
        Of the subscription and the guard condition (a node's own hub: the group of its
        other callbacks).
    """

    def __init__(self, node: Node, topic: str = "/l2f/lookahead", callback_group=None) -> None:
        self.topic = topic
        self._node = node
        self._messages: list[tuple[Callable[[LookAhead], None], Callable[[], bool]]] = []
        self._decoded: list[Callable] = []
        self._undecodable: list[Callable[[str], None]] = []
        # uas_id -> (newest message, time.monotonic() when taken); the longest waiting first.
        self._waiting: dict[int, tuple[LookAhead, float]] = {}
        self.superseded = 0
        """Look-aheads taken and never handed on: a newer one of the same UAS came first."""
        self.undecodable = 0
        """Messages taken that did not deserialise as a LookAhead (dropped)."""
        self._tick: tuple[int, float] | None = None  # (clock time [ns], first cycle's start)
        self._sub = node.create_subscription(
            LookAhead, topic, self._on_raw, LOOKAHEAD_QOS, callback_group=callback_group, raw=True
        )
        # rclpy 7.1's EventsExecutor refuses guard conditions ("not supported").
        self._more = (
            None
            if executor_kind() == "events"
            else node.create_guard_condition(self._hand_on_next, callback_group=callback_group)
        )

    def add_message(
        self, handler: Callable[[LookAhead], None], wanted: Callable[[], bool] = lambda: True
    ) -> None:
        """Call ``handler(msg)`` for every look-ahead handed on while ``wanted()``.

        A hub whose only handlers are of this kind and none wants messages (broadcast
        nodes relaying their CA-MPC node) takes and drops them without deserialising:
        ~90 us each, at 10 n a second, per process of one such node.
        """
        self._messages.append((handler, wanted))

    def add_decoded(self, handler: Callable) -> None:
        """Call ``handler(msg, data, error, taken_at)`` for every look-ahead handed on.

        ``data`` is the :class:`~l2f_deconflict.protocol.LookAheadData` of ``msg``
        (arrays read-only), or None when it is invalid, ``error`` then saying why;
        ``taken_at`` is the ``time.monotonic()`` at which the hub took it from the reader.
        """
        self._decoded.append(handler)

    def cycle_began(self, clock_ns: int, started: float) -> float:
        """When this host began its UAS' cycles of clock time ``clock_ns``: a ``time.monotonic()``.

        The first cycle of a clock time keeps its own ``started``; the later ones of the
        same time, which ran after it on the host's thread, get that one. A conflict a
        cycle reveals then counts the wait behind the host's other UAS, as one a
        look-ahead reveals counts it from when the hub took the look-ahead.
        """
        if self._tick is None or self._tick[0] != clock_ns:
            self._tick = (int(clock_ns), float(started))
        return self._tick[1]

    def add_undecodable(self, handler: Callable[[str], None]) -> None:
        """Call ``handler(error)`` for every message taken that does not deserialise.

        Such a message names no UAS: it is dropped, and each handler (a CA-MPC node's:
        a ``bad_input`` event) says why.
        """
        self._undecodable.append(handler)

    def check_topic(self, topic: str, owner: str) -> None:
        """Raise when a node configured for another topic is handed this hub."""
        if topic != self.topic:
            raise ValueError(
                f"{owner}: lookahead_topic {topic!r} differs from the host's {self.topic!r}"
            )

    @property
    def waiting(self) -> int:
        """UAS whose newest look-ahead waits to be handed on."""
        return len(self._waiting)

    def _on_raw(self, first: bytes) -> None:
        taken_at = time.monotonic()
        held = with_held(self._sub, first)
        if not self._decoded and not any(wanted() for _, wanted in self._messages):
            self._waiting.clear()
            return
        for raw in held:
            try:
                msg = deserialize_message(raw, LookAhead)
            except Exception as exc:  # noqa: BLE001 -- a malformed message is reported, not fatal
                self.undecodable += 1
                why = f"undecodable look-ahead dropped ({len(raw)} bytes): {exc}"
                for handler in self._undecodable:
                    handler(why)
                if not self._undecodable:  # else the handlers report it (events)
                    self._node.get_logger().warning(why, throttle_duration_sec=5.0)
                continue
            # Replacing a value keeps its key's place: a UAS does not lose its turn.
            self.superseded += msg.uas_id in self._waiting
            self._waiting[msg.uas_id] = (msg, taken_at)
        self._hand_on_next()

    def _hand_on_next(self) -> None:
        if self._more is None:
            while self._waiting:
                self._hand_on(*self._waiting.pop(next(iter(self._waiting))))
            return
        if not self._waiting:
            return
        msg, taken_at = self._waiting.pop(next(iter(self._waiting)))
        if self._waiting:
            self._more.trigger()
        self._hand_on(msg, taken_at)

    def _hand_on(self, msg: LookAhead, taken_at: float) -> None:
        for handler, wanted in self._messages:
            if wanted():
                handler(msg)
        if not self._decoded:
            return
        try:
            data, error = lookahead_to_data(msg, lookahead_name(msg)), ""
            data.states.setflags(write=False)
            data.tube_centers.setflags(write=False)
        except ValueError as exc:
            data, error = None, str(exc)
        for handler in self._decoded:
            handler(msg, data, error, taken_at)
