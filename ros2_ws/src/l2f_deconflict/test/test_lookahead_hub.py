"""The look-ahead hub over DDS: a busy host takes every held message, the newest per UAS on."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("l2f_interfaces")

from builtin_interfaces.msg import Time  # noqa: E402
from l2f_interfaces.msg import LookAhead  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402

from l2f_deconflict.nodes.conversions import make_lookahead  # noqa: E402
from l2f_deconflict.nodes.lookahead_hub import LookAheadHub  # noqa: E402
from l2f_deconflict.nodes.qos import LOOKAHEAD_QOS  # noqa: E402

TOPIC = "/l2f/hub_test"


def _lookahead(uas_id: int, sequence: int) -> LookAhead:
    ts = 0.1 * np.arange(41)
    states = np.column_stack([ts, 0 * ts + uas_id, 1 + 0 * ts, 1 + 0 * ts, 0 * ts, 0 * ts])
    return make_lookahead(
        uas_id=uas_id,
        priority=uas_id,
        sequence=sequence,
        source=0,
        t0=0.1 * sequence,
        dt=0.1,
        rho=0.1,
        validity=0.5,
        states=states,
        tube_centers=states[:, 0:3],
        frame_id="map",
        stamp=Time(),
    )


def test_a_late_hub_hands_on_the_newest_look_ahead_of_each_uas_once():
    # Ten look-aheads of two UAS wait in the reader while the host is busy. rclpy would
    # take one per wait; the hub takes them all in its one callback and hands on the
    # newest of each UAS, in arrival order, to the decoded and the raw handlers alike.
    context = Context()
    rclpy.init(context=context, domain_id=100 + os.getpid() % 50)
    host = Node("host", context=context)
    probe = Node("probe", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(host)
    try:
        hub = LookAheadHub(host, TOPIC)
        decoded, raw = [], []
        hub.add_decoded(lambda msg, data, error: decoded.append((msg.uas_id, data.sequence)))
        hub.add_raw(lambda b: raw.append(deserialize_message(b, LookAhead).sequence))
        pub = probe.create_publisher(LookAhead, TOPIC, LOOKAHEAD_QOS)
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.02)
        for seq in range(1, 6):
            for uas in (2, 3):
                pub.publish(_lookahead(uas, seq))
        time.sleep(0.5)  # all ten in the reader's history (depth 32)
        executor.spin_once(timeout_sec=1.0)
        assert decoded == [(2, 5), (3, 5)]
        assert raw == [5, 5] and hub.superseded == 8
        executor.spin_once(timeout_sec=0.2)
        assert len(decoded) == 2  # nothing left behind for a second wait

        pub.publish(_lookahead(2, 6))  # alone: handed on as it came
        deadline = time.monotonic() + 5.0
        while len(decoded) < 3 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert decoded[2:] == [(2, 6)] and raw[2:] == [6] and hub.superseded == 8
    finally:
        executor.shutdown(timeout_sec=1.0)
        for n in (host, probe):
            n.destroy_node()
        context.try_shutdown()
