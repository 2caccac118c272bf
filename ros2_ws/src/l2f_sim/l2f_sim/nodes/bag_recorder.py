"""Bag recorder node: writes every L2F topic, as raw CDR, into a rosbag2 (MCAP) directory.

Topics are discovered from the graph once a second: every topic whose name starts with one
of ``prefixes`` (default ``/l2f``, ``/uas_``, ``/clock``) is recorded with a QoS adapted to
its publishers, as ``ros2 bag record`` does (reliable only if every publisher is reliable,
transient-local only if every publisher is), so latched plans are caught even when the
recorder starts late. The publishers' QoS go into metadata.yaml (``offered_qos_profiles``)
for players.
"""

from __future__ import annotations

import importlib

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from l2f_deconflict.nodes.node_main import run_node
from l2f_sim.bag import BagWriter, l2f_typestore, qos_record


def adapted_qos(publisher_infos) -> QoSProfile:
    """Subscription QoS compatible with every publisher of a topic."""
    profiles = [info.qos_profile for info in publisher_infos]
    reliable = bool(profiles) and all(
        p.reliability == ReliabilityPolicy.RELIABLE for p in profiles
    )
    latched = bool(profiles) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles
    )
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=100,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


class BagRecorder(Node):
    """Records discovered topics into ``bag_path`` until destroyed."""

    def __init__(
        self, bag_path: str | None = None, context=None, discovery_period_s: float = 1.0
    ) -> None:
        super().__init__("bag_recorder", context=context)
        desc = ParameterDescriptor
        path = self.declare_parameter("bag_path", bag_path or "", desc(description="new dir"))
        prefixes = self.declare_parameter(
            "prefixes", ["/l2f", "/uas_", "/clock"], desc(description="topic name prefixes")
        )
        period = self.declare_parameter(
            "discovery_period_s",
            float(discovery_period_s),
            desc(description="how often the graph is searched for new topics [s]"),
        ).value
        if not path.value:
            raise ValueError("parameter bag_path is empty")
        if not period > 0.0:
            raise ValueError(f"parameter discovery_period_s must be > 0, got {period}")
        self._prefixes = tuple(prefixes.value)
        self._store = l2f_typestore()
        self._bag = BagWriter(path.value, self._store)
        self._subs = {}
        flush = self.declare_parameter(
            "flush_period_s",
            1.0,
            desc(description="messages are put on disk this often (crash safety) [s]"),
        ).value
        if not flush > 0.0:
            raise ValueError(f"parameter flush_period_s must be > 0, got {flush}")
        self._discover()
        self.create_timer(float(period), self._discover)
        self.create_timer(float(flush), self._bag.flush)

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic."""
        return dict(self._bag.counts)

    def matched_publishers(self, topic: str) -> int:
        """Publishers the recording subscription of ``topic`` is matched with (0: none yet)."""
        sub = self._subs.get(topic)
        return 0 if sub is None else sub.get_publisher_count()

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or not topic.startswith(self._prefixes):
                continue
            msgtype = types[0]
            if msgtype not in self._store.fielddefs:
                self.get_logger().warning(f"not recording {topic}: unknown type {msgtype}")
                self._subs[topic] = None
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            offered = [
                qos_record(
                    i.qos_profile.reliability == ReliabilityPolicy.RELIABLE,
                    i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL,
                    i.qos_profile.depth,
                )
                for i in infos
            ]
            self._bag.add_topic(topic, msgtype, offered)
            cls = _message_class(msgtype)
            self._subs[topic] = self.create_subscription(
                cls,
                topic,
                lambda data, t=topic: self._write(t, data),
                adapted_qos(infos),
                raw=True,
                # No QoS event handlers: the QoS is adapted to the publishers, and the
                # single-threaded executor rebuilds its wait set over every handler at
                # every message (a 24-UAS fleet records about 1700 a second).
                event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False),
            )

    def _write(self, topic: str, data: bytes) -> None:
        self._bag.write(topic, self.get_clock().now().nanoseconds, data)

    def destroy_node(self) -> None:
        """Close the bag (metadata.yaml) before the node goes."""
        self._bag.close()
        super().destroy_node()


def _message_class(msgtype: str):
    """``pkg/msg/Name`` -> the generated Python class (rosidl_runtime_py is not on PyPI)."""
    package, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def main(args=None) -> None:
    """Run the recorder until shutdown; the bag is closed on the way out."""
    run_node(BagRecorder, args)


if __name__ == "__main__":
    main()
