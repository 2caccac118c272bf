"""Bag player node: republishes a rosbag2 directory's messages over DDS with their timing.

Messages go out as the CDR bytes stored (never deserialised), spaced as they were recorded
(receive times) divided by ``rate``. Publishers are RELIABLE (they match best-effort and
reliable subscribers alike, and a reliable recorder gets a lossless copy); topics whose
recorded publishers were all TRANSIENT_LOCAL (the latched plans; ``.../plan`` by name in a
bag without recorded QoS) are TRANSIENT_LOCAL again, so a late subscriber still gets them.
``/clock`` is replayed like any topic when the bag has it (nodes on ``use_sim_time`` then
follow the recorded simulated time), as ``ros2 bag play`` does with a recorded clock.
"""

from __future__ import annotations

import time
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import QosDurability

from l2f_sim.bag import bag_offered_qos, bag_topics, read_bag_raw
from l2f_sim.nodes.bag_recorder import _message_class

LATCHED_SUFFIXES = ("/plan",)


def replay_qos(topic: str, offered=()) -> QoSProfile:
    """RELIABLE; TRANSIENT_LOCAL when every recorded publisher was (else by topic name)."""
    if offered:
        latched = all(q.durability == QosDurability.TRANSIENT_LOCAL for q in offered)
    else:  # a bag without recorded QoS: the project's latched topics by name
        latched = topic.endswith(LATCHED_SUFFIXES)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1 if latched else 100,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


class BagPlayer(Node):
    """One publisher per recorded topic; :meth:`play` sends the messages."""

    def __init__(
        self, bag_path: str | Path, topics: list[str] | None = None, context=None
    ) -> None:
        super().__init__("bag_player", context=context)
        self._path = Path(bag_path)
        found = bag_topics(self._path)
        if topics:
            unknown = sorted(set(topics) - set(found))
            if unknown:
                raise ValueError(f"topics {unknown} are not in {self._path} (has {sorted(found)})")
            found = {t: found[t] for t in topics}
        self._topics = found
        offered = bag_offered_qos(self._path)
        self._pubs = {
            t: self.create_publisher(_message_class(m), t, replay_qos(t, offered.get(t, ())))
            for t, m in found.items()
        }
        self.sent: dict[str, int] = dict.fromkeys(found, 0)

    @property
    def topics(self) -> dict[str, str]:
        """Topic -> type of what is replayed."""
        return dict(self._topics)

    def unmatched(self, subscribers: int = 1) -> list[str]:
        """Topics with fewer than ``subscribers`` matched subscriptions."""
        return [t for t, p in self._pubs.items() if p.get_subscription_count() < subscribers]

    def wait_for_subscribers(self, executor, subscribers: int, timeout_s: float) -> list[str]:
        """Spin until every topic has ``subscribers`` subscriptions; the ones still lacking."""
        deadline = time.monotonic() + timeout_s
        while self.unmatched(subscribers) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        return self.unmatched(subscribers)

    def play(self, executor, rate: float = 1.0) -> int:
        """Publish every message at its recorded time / ``rate``; the number sent."""
        if not rate > 0.0:
            raise ValueError(f"rate must be > 0, got {rate!r}")
        t_wall0 = time.monotonic()
        t_bag0 = None
        count = 0
        for m in read_bag_raw(self._path, list(self._topics)):
            t_bag0 = m.stamp_ns if t_bag0 is None else t_bag0
            target = t_wall0 + (m.stamp_ns - t_bag0) * 1e-9 / rate
            while (wait := target - time.monotonic()) > 0:
                executor.spin_once(timeout_sec=wait)
            self._pubs[m.topic].publish(m.data)
            self.sent[m.topic] += 1
            count += 1
            if not self.context.ok():
                break
        return count
