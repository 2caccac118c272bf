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

The hub hands on one message per executor wait, as rclpy takes them, and a busy host
falls behind: 16-UAS circle swaps report 15-500 peer expiries a 6 s flight. Tried and
reverted (session 15): taking every held message in the callback and handing on the
newest of each UAS. No expiries in 12 of 14 such runs, but the batch (up to one
look-ahead per UAS for each of the host's nodes, with the exchanges they start) ran in
one callback and held the hosts' cycles back: 24 UAS then missed 16-40 % of their
10 Hz cycles against 0.6-1.1 %, and flew 0.028 m apart against 0.058-0.081 m.
"""

from __future__ import annotations

from collections.abc import Callable

from l2f_interfaces.msg import LookAhead
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from l2f_deconflict.nodes.conversions import lookahead_name, lookahead_to_data
from l2f_deconflict.nodes.qos import LOOKAHEAD_QOS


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
        Of the subscription (a node's own hub: the group of its other callbacks).
    """

    def __init__(self, node: Node, topic: str = "/l2f/lookahead", callback_group=None) -> None:
        self.topic = topic
        self._node = node
        self._raw: list[Callable[[bytes], None]] = []
        self._decoded: list[Callable] = []
        node.create_subscription(
            LookAhead, topic, self._on_raw, LOOKAHEAD_QOS, callback_group=callback_group, raw=True
        )

    def add_raw(self, handler: Callable[[bytes], None]) -> None:
        """Call ``handler(serialized bytes)`` for every message (decoding is its business)."""
        self._raw.append(handler)

    def add_decoded(self, handler: Callable) -> None:
        """Call ``handler(msg, data, error)`` for every message, decoded once for all.

        ``data`` is the :class:`~l2f_deconflict.protocol.LookAheadData` of ``msg``
        (arrays read-only), or None when it is invalid, ``error`` then saying why.
        """
        self._decoded.append(handler)

    def check_topic(self, topic: str, owner: str) -> None:
        """Raise when a node configured for another topic is handed this hub."""
        if topic != self.topic:
            raise ValueError(
                f"{owner}: lookahead_topic {topic!r} differs from the host's {self.topic!r}"
            )

    def _on_raw(self, data: bytes) -> None:
        for handler in self._raw:
            handler(data)
        if not self._decoded:
            return
        try:
            msg = deserialize_message(data, LookAhead)
        except Exception as exc:  # noqa: BLE001 -- a malformed message is logged, not fatal
            self._node.get_logger().warning(
                f"undecodable look-ahead dropped: {exc}", throttle_duration_sec=5.0
            )
            return
        try:
            data, error = lookahead_to_data(msg, lookahead_name(msg)), ""
            data.states.setflags(write=False)
            data.tube_centers.setflags(write=False)
        except ValueError as exc:
            data, error = None, str(exc)
        for handler in self._decoded:
            handler(msg, data, error)
