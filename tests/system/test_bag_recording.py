"""Recording real DDS traffic into a rosbag2 (MCAP) directory and reading it back."""

from __future__ import annotations

import time

import pytest
import yaml
from l2f_interfaces.msg import Event, MissionPlan
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from l2f_deconflict.nodes.qos import LATCHED_QOS, PROTOCOL_QOS
from l2f_sim.bag import l2f_typestore, read_bag
from l2f_sim.nodes.bag_recorder import BagRecorder

pytestmark = pytest.mark.system


def test_recorder_writes_a_bag_readable_with_the_right_content(tmp_path, rclpy_context):
    talker = Node("talker", context=rclpy_context)
    events = talker.create_publisher(Event, "/l2f/events", PROTOCOL_QOS)
    plans = talker.create_publisher(MissionPlan, "/uas_3/plan", LATCHED_QOS)
    plans.publish(MissionPlan(uas_id=3, rho=0.0625, dt=0.1))  # latched, before the recorder
    recorder = BagRecorder(str(tmp_path / "bag"), context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(talker)
    executor.add_node(recorder)
    deadline = time.monotonic() + 15.0
    sent = 0
    started_ns = time.time_ns()

    def done():
        counts = recorder.counts
        return counts.get("/l2f/events", 0) >= 5 and counts.get("/uas_3/plan", 0) >= 1

    while time.monotonic() < deadline and not done():
        if "/l2f/events" in recorder.counts:
            events.publish(Event(uas_id=1, peer_id=2, code="conflict_detected", value=float(sent)))
            sent += 1
        executor.spin_once(timeout_sec=0.05)
        recorder.drain()  # its subscriptions are polled, not spun
    recorder.destroy_node()
    talker.destroy_node()
    ended_ns = time.time_ns()

    meta = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())
    assert meta["rosbag2_bagfile_information"]["storage_identifier"] == "mcap"
    store = l2f_typestore()
    got = list(read_bag(tmp_path / "bag", store))
    ev = [m.msg for m in got if m.topic == "/l2f/events"]
    assert len(ev) >= 5 and [e.value for e in ev[:3]] == [0.0, 1.0, 2.0]
    assert all(e.code == "conflict_detected" and e.peer_id == 2 for e in ev)
    # Stamped with their reception (system clock), written in that order.
    stamps = [m.stamp_ns for m in got if m.topic == "/l2f/events"]
    assert stamps == sorted(stamps) and started_ns <= stamps[0] <= stamps[-1] <= ended_ns
    plan = [m.msg for m in got if m.topic == "/uas_3/plan"]
    assert len(plan) == 1 and plan[0].uas_id == 3 and plan[0].rho == 0.0625
    types = {m.topic: m.msgtype for m in got}
    assert types["/uas_3/plan"] == "l2f_interfaces/msg/MissionPlan"


@pytest.mark.parametrize("name", ["discovery_period_s", "flush_period_s", "drain_period_s"])
def test_a_bad_period_is_refused_by_name_before_the_bag_is_created(tmp_path, rclpy_context, name):
    from rclpy.parameter import Parameter

    with pytest.raises(ValueError, match=f"parameter {name} must be > 0, got -0.5"):
        BagRecorder(
            str(tmp_path / "bag"),
            context=rclpy_context,
            parameter_overrides=[Parameter(name, value=-0.5)],
        )
    assert not (tmp_path / "bag").exists()
