"""Bag recorder node: writes every L2F topic, as raw CDR, into a rosbag2 (MCAP) directory.

Topics are discovered from the graph once a second: every topic whose name starts with one
of ``prefixes`` (default ``/l2f``, ``/uas_``, ``/clock``) is recorded with a QoS adapted to
its publishers, as ``ros2 bag record`` does (reliable only if every publisher is reliable,
transient-local only if every publisher is), so latched plans are caught even when the
recorder starts late. The publishers' QoS go into metadata.yaml (``offered_qos_profiles``)
for players. Each message is stamped with its reception time (the middleware's
``received_timestamp``, system clock), as ``ros2 bag record`` does.

Spinning. Handed one message per callback, a recorder pays rclpy's wait-set rebuild over
every subscription for each message: in a 16-UAS flight (about 130 topics, 1,000 messages
a second) that was 70 % of the recording process' CPU, 0.3 of this machine's 2 cores.
The recording subscriptions are therefore polled (:mod:`l2f_core.ros.polling`):
:func:`record_for` wakes every ``drain_period_s``, writes what they hold
(:meth:`BagRecorder.drain`; a depth of 100 holds seconds of any topic) and gives the
executor, which then waits on the timers only, one turn.

Until the simulator starts its clock, the recorder reports on ``/bag_recorder/matches``
how many publishers each recording subscription is matched with
(:data:`~l2f_core.ros.readiness.RECORDING_MATCHED`): the simulator holds t = 0 until every
publisher it sees on a recorded topic is matched, so the bag holds each topic from its
first message.
"""

from __future__ import annotations

import importlib
import json
import struct
import time

from l2f_interfaces.msg import Event
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from l2f_core.ros.node_main import run_node
from l2f_core.ros.parameters import ParameterBinding
from l2f_core.ros.polling import PolledGroup, take_all
from l2f_core.ros.qos import LATCHED_QOS
from l2f_core.ros.readiness import RECORDER_MATCHES_TOPIC, RECORDING_MATCHED
from l2f_sim.bag import BagWriter, l2f_typestore, qos_record
from l2f_sim.nodes.recorder_parameters import BAG_RECORDER_PARAMETERS
from l2f_sim.nodes.recorder_parameters import (
    RECORDED_PREFIXES as RECORDED_PREFIXES,  # importable here
)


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


CLOCK_TOPIC = "/clock"

MATCH_REPORT_PERIOD_S = 0.1
"""How often [s, wall] the matches are checked (and reported when changed) before t > 0."""

RECORDER_NODE_NAME = "bag_recorder"
"""The recorder's node name (the simulator's ``wait_for_recorder`` looks for it)."""


class BagRecorder(Node):
    """Records discovered topics into ``bag_path`` until destroyed."""

    def __init__(
        self,
        bag_path: str | None = None,
        context=None,
        discovery_period_s: float = 1.0,
        **node_kwargs,
    ) -> None:
        super().__init__(RECORDER_NODE_NAME, context=context, **node_kwargs)
        values = ParameterBinding(
            self,
            BAG_RECORDER_PARAMETERS,
            {"bag_path": bag_path or "", "discovery_period_s": float(discovery_period_s)},
        ).values
        if not values["bag_path"]:
            raise ValueError("parameter bag_path is empty")
        period = values["discovery_period_s"]
        flush = values["flush_period_s"]
        self.drain_period_s = values["drain_period_s"]
        self._prefixes = tuple(values["prefixes"])
        self._store = l2f_typestore()
        self._bag = BagWriter(values["bag_path"], self._store)  # last: every parameter is valid
        self._subs = {}
        self._polled = PolledGroup()
        self._matches_pub = self.create_publisher(Event, RECORDER_MATCHES_TOPIC, LATCHED_QOS)
        self._reported: dict[str, int] | None = None
        self._discover()
        # Wall-clock housekeeping: on /clock (use_sim_time) these timers would not fire
        # while the simulator holds t = 0 waiting for this recorder to subscribe.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(float(period), self._discover, clock=steady)
        self.create_timer(float(flush), self._bag.flush, clock=steady)
        self._match_timer = self.create_timer(
            MATCH_REPORT_PERIOD_S, self._report_matches, clock=steady
        )

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic."""
        return dict(self._bag.counts)

    def matched_publishers(self, topic: str) -> int:
        """Publishers the recording subscription of ``topic`` is matched with (0: none yet)."""
        sub = self._subs.get(topic)
        return 0 if sub is None else sub.get_publisher_count()

    def _report_matches(self) -> None:
        matches = {topic: sub.get_publisher_count() for topic, sub in self._subs.items() if sub}
        if matches == self._reported:
            return
        msg = Event(level=Event.LEVEL_INFO, code=RECORDING_MATCHED)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.detail = json.dumps(matches, sort_keys=True)
        self._matches_pub.publish(msg)
        self._reported = matches

    def _clock_seen(self, data: bytes) -> None:
        # A /clock message past t = 0: the simulator has started, the reports are over.
        # CDR: a 4-byte encapsulation header, then int32 sec and uint32 nanosec.
        if len(data) >= 12:
            order = "<" if data[1] & 1 else ">"
            sec, nanosec = struct.unpack_from(order + "iI", data, 4)
            if sec or nanosec:
                self._match_timer.cancel()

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
                lambda data, info, t=topic: self._write(t, data, info),
                adapted_qos(infos),
                callback_group=self._polled,
                raw=True,
                # No QoS event handlers: the QoS is adapted to the publishers, and an
                # executor that ignores the polled group would wait on each of them.
                event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False),
            )

    def drain(self) -> int:
        """Write every message the subscriptions hold, in order of reception; how many."""
        taken = [
            (self._stamp_ns(info), topic, data)
            for topic, sub in self._subs.items()
            if sub is not None
            for data, info in take_all(sub)
        ]
        taken.sort(key=lambda item: item[0])
        for stamp_ns, topic, data in taken:
            self._bag.write(topic, stamp_ns, data)
            if topic == CLOCK_TOPIC and not self._match_timer.is_canceled():
                self._clock_seen(data)
        return len(taken)

    def _write(self, topic: str, data: bytes, info) -> None:
        self._bag.write(topic, self._stamp_ns(info), data)
        if topic == CLOCK_TOPIC and not self._match_timer.is_canceled():
            self._clock_seen(data)

    def _stamp_ns(self, info) -> int:
        # A middleware without reception times reports 0: then the time it is taken.
        received = int(info.get("received_timestamp", 0))
        return received if received > 0 else self.get_clock().now().nanoseconds

    def destroy_node(self) -> None:
        """Write what the subscriptions still hold, close the bag (metadata.yaml), go."""
        self.drain()
        self._bag.close()
        super().destroy_node()


def _message_class(msgtype: str):
    """``pkg/msg/Name`` -> the generated Python class (rosidl_runtime_py is not on PyPI)."""
    package, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def record_for(executor, recorder: BagRecorder, seconds: float) -> None:
    """Record for ``seconds`` [s, wall] with ``executor``, which spins ``recorder``.

    Every ``drain_period_s``: :meth:`BagRecorder.drain`, then one executor turn that does
    not wait (the discovery and flush timers, whatever else ``executor`` spins).
    """
    end = time.monotonic() + seconds
    while recorder.context.ok():
        time.sleep(max(0.0, min(recorder.drain_period_s, end - time.monotonic())))
        try:
            recorder.drain()
            executor.spin_once(timeout_sec=0.0)
        except _rclpy.RCLError:
            # Ctrl-C shuts the context down from the signal handler, most often while this
            # loop sleeps: the next wait set or take then fails. That is the end, not an error.
            if recorder.context.ok():
                raise
            return
        if time.monotonic() >= end:
            return


def _spin(recorder: BagRecorder) -> None:
    # Single-threaded: the events executor takes subscription messages itself.
    executor = SingleThreadedExecutor(context=recorder.context)
    executor.add_node(recorder)
    while recorder.context.ok():
        record_for(executor, recorder, 1.0)


def main(args=None) -> None:
    """Run the recorder until shutdown; the bag is closed on the way out."""
    run_node(BagRecorder, args, spin=_spin)


if __name__ == "__main__":
    main()
