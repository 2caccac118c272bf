"""Polled subscriptions: the executor leaves them alone, their owner takes the messages."""

from __future__ import annotations

import time

import pytest
from l2f_interfaces.msg import Event
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from l2f_core.ros.polling import PolledGroup, take_all
from l2f_core.ros.qos import PROTOCOL_QOS

pytestmark = pytest.mark.nodes


def test_a_polled_subscription_is_not_spun_and_take_all_returns_its_messages_in_order(
    rclpy_context, spin_until
):
    node = Node("polling_test", context=rclpy_context)
    pub = node.create_publisher(Event, "/l2f/polling_test", PROTOCOL_QOS)
    called = []
    sub = node.create_subscription(
        Event, "/l2f/polling_test", called.append, PROTOCOL_QOS, callback_group=PolledGroup()
    )
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    try:
        assert spin_until(executor, lambda: pub.get_subscription_count() == 1)
        before = time.time_ns()
        for k in range(5):
            pub.publish(Event(code="polled", value=float(k)))
        time.sleep(0.2)
        assert not spin_until(executor, lambda: bool(called), timeout_s=0.3)
        taken = take_all(sub)
        after = time.time_ns()
        assert [msg.value for msg, _ in taken] == [0.0, 1.0, 2.0, 3.0, 4.0]
        received = [info["received_timestamp"] for _, info in taken]
        assert received == sorted(received) and before <= received[0] <= received[-1] <= after
        assert take_all(sub) == [] and called == []
        node.destroy_subscription(sub)
        assert take_all(sub) == []  # destroyed: holds nothing, raises nothing
    finally:
        node.destroy_node()


def test_a_spun_callback_takes_what_is_held_behind_its_message(rclpy_context, spin_until):
    # rclpy hands a spun subscription one message per wait; with with_held the callback
    # takes the rest itself, so one wait handles every message queued (in order).
    from l2f_core.ros.polling import with_held

    node = Node("held_test", context=rclpy_context)
    pub = node.create_publisher(Event, "/l2f/held_test", PROTOCOL_QOS)
    handled, calls = [], []

    def on_event(msg):
        calls.append(msg.value)
        handled.extend(m.value for m in with_held(sub, msg))

    sub = node.create_subscription(Event, "/l2f/held_test", on_event, PROTOCOL_QOS)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    try:
        assert spin_until(executor, lambda: pub.get_subscription_count() == 1)
        for k in range(5):
            pub.publish(Event(code="held", value=float(k)))
        time.sleep(0.2)
        executor.spin_once(timeout_sec=1.0)
        assert calls == [0.0] and handled == [0.0, 1.0, 2.0, 3.0, 4.0]
        assert not spin_until(executor, lambda: len(calls) > 1, timeout_s=0.3)
    finally:
        node.destroy_node()
