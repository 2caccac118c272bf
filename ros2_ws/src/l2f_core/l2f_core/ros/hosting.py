"""A node a host of many UAS can build lean (``l2f_sim``'s ``uas_host --uas-ids``).

rclpy's single-threaded executor rebuilds its wait set from every entity of every node
it spins, on every cycle. Each publisher and subscription brings QoS event handlers
(rclpy's defaults log incompatible-QoS and incompatible-type events), and each node six
parameter services, so a process hosting 32 UAS of three nodes waits on more than a
thousand handlers whose events almost never come: profiled, about half of such a host's
CPU goes into building wait sets. :class:`HostableNode` takes ``qos_events=False`` to
create its topics without those handlers; a host passes it (and
``start_parameter_services=False``) only for the UAS it hosts, and keeps both on its own
node. A node started alone (``ros2 run``) is built as any rclpy node.
"""

from __future__ import annotations

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node


class HostableNode(Node):
    """``rclpy.node.Node`` with ``qos_events``: False creates topics without event handlers."""

    def __init__(self, node_name: str, *, qos_events: bool = True, **kwargs) -> None:
        self._qos_events = bool(qos_events)  # before Node.__init__: it creates a publisher
        super().__init__(node_name, **kwargs)

    def create_publisher(self, *args, **kwargs):
        """As rclpy's; without QoS event handlers when built with ``qos_events=False``."""
        if not self._qos_events and kwargs.get("event_callbacks") is None:
            kwargs["event_callbacks"] = PublisherEventCallbacks(use_default_callbacks=False)
        return super().create_publisher(*args, **kwargs)

    def create_subscription(self, *args, **kwargs):
        """As rclpy's; without QoS event handlers when built with ``qos_events=False``."""
        if not self._qos_events and kwargs.get("event_callbacks") is None:
            kwargs["event_callbacks"] = SubscriptionEventCallbacks(use_default_callbacks=False)
        return super().create_subscription(*args, **kwargs)
