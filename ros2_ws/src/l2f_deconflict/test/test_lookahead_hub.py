"""The look-ahead hub over DDS: every held message taken, the newest per UAS handed on."""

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

from l2f_core.ros.executors import (  # noqa: E402
    EXECUTOR_ENV,
    executor_kind,
    make_executor,
)
from l2f_core.ros.qos import LOOKAHEAD_QOS  # noqa: E402
from l2f_deconflict.nodes.conversions import make_lookahead  # noqa: E402
from l2f_deconflict.nodes.lookahead_hub import LookAheadHub  # noqa: E402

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


@pytest.fixture()
def host():
    """(host node, probe node, executor spinning the host only) on a private domain."""
    context = Context()
    rclpy.init(context=context, domain_id=200 + os.getpid() % 30)
    host, probe = Node("host", context=context), Node("probe", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(host)
    try:
        yield host, probe, executor
    finally:
        executor.shutdown(timeout_sec=1.0)
        for n in (host, probe):
            n.destroy_node()
        context.try_shutdown()


def _publisher(probe: Node):
    pub = probe.create_publisher(LookAhead, TOPIC, LOOKAHEAD_QOS)
    deadline = time.monotonic() + 10.0
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.02)
    return pub


def _spin_until(executor, done, timeout=5.0):
    deadline = time.monotonic() + timeout
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)


def test_a_late_hub_loses_no_uas_and_hands_on_the_newest_of_each_one_per_callback(host):
    # Fifteen look-aheads of three UAS wait in the reader while the host is busy. rclpy
    # takes one per wait, and with the reader full the history drops the oldest, UAS by
    # UAS as they happen to come. The hub takes all fifteen in its first callback, hands
    # on the newest of UAS 2 (the first to wait) to every handler, and the newest of 3
    # and 4 in the callbacks its guard condition brings, with no further message.
    node, probe, executor = host
    hub = LookAheadHub(node, TOPIC)
    decoded, messages = [], []
    hub.add_decoded(lambda msg, data, error, taken: decoded.append((msg.uas_id, data.sequence)))
    hub.add_message(lambda msg: messages.append((msg.uas_id, msg.sequence)))
    pub = _publisher(probe)
    for seq in range(1, 6):
        for uas in (2, 3, 4):
            pub.publish(_lookahead(uas, seq))
    time.sleep(0.5)  # all fifteen in the reader's history (depth 32)
    executor.spin_once(timeout_sec=1.0)
    assert decoded == [(2, 5)] and hub.waiting == 2 and hub.superseded == 12
    _spin_until(executor, lambda: hub.waiting == 0)
    assert decoded == [(2, 5), (3, 5), (4, 5)] and messages == decoded


def test_under_the_events_executor_a_hub_hands_on_every_waiting_uas_at_once(monkeypatch):
    # rclpy's EventsExecutor has no guard conditions: a hub that made one would raise
    # "Guard conditions not supported" at its first spin and end the process.
    monkeypatch.setenv(EXECUTOR_ENV, "events")
    if executor_kind() != "events":
        pytest.skip("this rclpy has no EventsExecutor")
    context = Context()
    rclpy.init(context=context, domain_id=200 + os.getpid() % 30)
    node, probe = Node("host", context=context), Node("probe", context=context)
    executor = make_executor(context)
    try:
        hub = LookAheadHub(node, TOPIC)
        got = []
        hub.add_decoded(lambda msg, data, error, taken: got.append((msg.uas_id, data.sequence)))
        executor.add_node(node)
        pub = _publisher(probe)
        for seq in (1, 2):
            for uas in (2, 3, 4):
                pub.publish(_lookahead(uas, seq))
        _spin_until(executor, lambda: dict(got) == {2: 2, 3: 2, 4: 2})
        assert dict(got) == {2: 2, 3: 2, 4: 2} and hub.waiting == 0  # the newest last
        for uas in (2, 3, 4):
            seqs = [seq for u, seq in got if u == uas]
            assert seqs == sorted(seqs)  # each UAS' look-aheads in order
    finally:
        executor.shutdown(timeout_sec=1.0)
        for n in (node, probe):
            n.destroy_node()
        context.try_shutdown()


def test_a_look_ahead_that_comes_while_its_uas_waits_replaces_it_in_its_turn(host):
    node, probe, executor = host
    hub = LookAheadHub(node, TOPIC)
    got = []
    hub.add_decoded(lambda msg, data, error, taken: got.append((msg.uas_id, data.sequence, taken)))
    pub = _publisher(probe)
    before = time.monotonic()
    for uas in (5, 6, 7):
        pub.publish(_lookahead(uas, 1))
    time.sleep(0.5)
    executor.spin_once(timeout_sec=1.0)
    assert [g[:2] for g in got] == [(5, 1)]
    pub.publish(_lookahead(6, 2))  # newer than the one of UAS 6 waiting
    time.sleep(0.3)
    _spin_until(executor, lambda: len(got) == 3)
    assert [g[:2] for g in got] == [(5, 1), (6, 2), (7, 1)] and hub.superseded == 1
    # Each with the time it was taken from the reader: the latency's start.
    assert before <= got[0][2] == got[2][2] < got[1][2] <= time.monotonic()
    executor.spin_once(timeout_sec=0.2)
    assert len(got) == 3 and hub.waiting == 0


def test_a_hub_whose_message_handlers_want_none_drops_what_it_takes(host):
    # A broadcast node relaying its CA-MPC node wants no peer look-aheads: its own hub
    # takes and drops them, and once it wants them again hands on only what comes after.
    node, probe, executor = host
    hub = LookAheadHub(node, TOPIC)
    state = {"wanted": False}
    got = []
    hub.add_message(lambda msg: got.append(msg.sequence), wanted=lambda: state["wanted"])
    pub = _publisher(probe)
    for seq in (1, 2):
        pub.publish(_lookahead(3, seq))
    time.sleep(0.3)
    _spin_until(executor, lambda: False, timeout=0.5)
    assert got == [] and hub.waiting == 0 and hub.superseded == 0
    state["wanted"] = True
    pub.publish(_lookahead(3, 3))
    _spin_until(executor, lambda: got)
    assert got == [3]


def test_the_cycles_of_one_clock_time_count_from_the_first_of_them(host):
    # A host's UAS run their cycles of a clock time one after the other: a later one's
    # latency starts with the first one, as a look-ahead's starts when the hub took it.
    hub = LookAheadHub(host[0], TOPIC)
    assert hub.cycle_began(100_000_000, 5.00) == 5.00
    assert hub.cycle_began(100_000_000, 5.03) == 5.00  # same clock time: the first's start
    assert hub.cycle_began(200_000_000, 5.10) == 5.10  # the next tick begins anew
    assert hub.cycle_began(200_000_000, 5.18) == 5.10


def test_a_message_that_does_not_deserialise_is_reported_and_the_hub_goes_on(host):
    # Bytes on the topic that are no LookAhead (a truncated or foreign payload): each
    # undecodable handler is told why (a CA-MPC node's: a bad_input event), nothing is
    # handed on, and the next look-ahead is.
    node, probe, executor = host
    hub = LookAheadHub(node, TOPIC)
    errors, decoded = [], []
    hub.add_undecodable(errors.append)
    hub.add_decoded(lambda msg, data, error, taken: decoded.append(msg.uas_id))
    pub = _publisher(probe)
    pub.publish(b"\x00\x01\x00\x00" + b"\xff" * 8)  # a CDR header, then garbage
    _spin_until(executor, lambda: errors)
    assert len(errors) == 1 and "undecodable look-ahead dropped (12 bytes)" in errors[0]
    assert hub.undecodable == 1 and decoded == []
    pub.publish(_lookahead(4, 1))
    _spin_until(executor, lambda: decoded)
    assert decoded == [4] and len(errors) == 1
