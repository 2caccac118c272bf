"""Recording real DDS traffic into a rosbag2 (MCAP) directory and reading it back."""

from __future__ import annotations

import signal
import subprocess
import time

import pytest
import yaml
from l2f_interfaces.msg import Event, MissionPlan
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from l2f_core.ros.qos import LATCHED_QOS, PROTOCOL_QOS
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


def test_on_sim_time_held_at_zero_the_recorder_still_discovers_new_topics(tmp_path, rclpy_context):
    # The simulator holds /clock at t = 0 until the recorder reads the fleet's topics: a
    # recorder on sim time whose discovery ran on that clock never subscribed (the launch
    # file's recorder; the flight then started after the simulator's start timeout).
    from builtin_interfaces.msg import Time
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    from l2f_sim.nodes.simulator_node import CLOCK_QOS

    talker = Node("talker", context=rclpy_context)
    clock = talker.create_publisher(Clock, "/clock", CLOCK_QOS)
    recorder = BagRecorder(
        str(tmp_path / "bag"),
        context=rclpy_context,
        discovery_period_s=0.2,
        parameter_overrides=[Parameter("use_sim_time", value=True)],
    )
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(talker)
    executor.add_node(recorder)
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and recorder.matched_publishers("/clock") == 0:
        clock.publish(Clock(clock=Time()))
        executor.spin_once(timeout_sec=0.05)
    assert recorder.get_clock().now().nanoseconds == 0  # on /clock, held at 0
    events = talker.create_publisher(Event, "/l2f/events", PROTOCOL_QOS)  # after the start
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and recorder.matched_publishers("/l2f/events") == 0:
        clock.publish(Clock(clock=Time()))
        executor.spin_once(timeout_sec=0.05)
    assert recorder.matched_publishers("/l2f/events") == 1
    assert events.get_subscription_count() == 1
    recorder.destroy_node()
    talker.destroy_node()


@pytest.mark.parametrize("sigint_ignored", [False, True])
def test_ctrl_c_stops_the_recorder_process_cleanly_with_its_bag_closed(
    tmp_path, ros_env, sigint_ignored
):
    # The bag_recorder executable (the launch file's and the network hosts' recorder):
    # SIGINT ends it with status 0 and no traceback. A process started as a shell's
    # background job (or by one) inherits SIGINT ignored: Python raises no
    # KeyboardInterrupt, and rclpy's own handler shuts the context down under the loop.
    from l2f_sim.launcher import resolve_executable

    def start_like_a_background_job():
        signal.signal(signal.SIGINT, signal.SIG_IGN)

    bag = tmp_path / "bag"
    proc = subprocess.Popen(
        [str(resolve_executable("l2f_sim", "bag_recorder")), "--ros-args"]
        + ["-p", f"bag_path:={bag}"],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        preexec_fn=start_like_a_background_job if sigint_ignored else None,
    )
    deadline = time.monotonic() + 30.0
    while not (bag / "metadata.yaml").exists() and not any(bag.glob("*.mcap")):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()[0]
        time.sleep(0.1)
    time.sleep(1.0)  # the recording loop under way
    proc.send_signal(signal.SIGINT)
    out = proc.communicate(timeout=30)[0]
    assert proc.returncode == 0, out
    assert "Traceback" not in out, out
    assert (bag / "metadata.yaml").is_file()
