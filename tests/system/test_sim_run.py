"""``l2f sim`` end to end: real processes, real DDS, real PyBullet; the bag is the evidence.

* head-on without deconfliction: the plans conflict, so the flown separation in the bag
  falls below delta and the collision is reported; the bag replayed over DDS into a second
  recorder gives the same metrics;
* a node that dies stops the run with a message naming it, and the bag is still readable;
* Ctrl-C stops everything: no process of the run is left; nor when the launcher itself is
  killed outright (SIGKILL);
* head-on with deconfliction (the CA-MPC nodes, when installed): separated, no collision.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rclpy.executors import SingleThreadedExecutor

from l2f_sim.analysis import analyze_bag
from l2f_sim.bag import bag_offered_qos, l2f_typestore, read_bag
from l2f_sim.nodes.bag_recorder import BagRecorder, record_for

pytestmark = pytest.mark.system

SIM = [sys.executable, "-m", "l2f_sim.sim_cli"]


def _descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (from /proc)."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    out, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            if c not in out:
                out.add(c)
                todo.append(c)
    return out


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def _alive(pids) -> list[int]:
    alive = []
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.append(pid)
    return alive


def _run(argv, env, timeout: float) -> subprocess.CompletedProcess:
    """Run a command to completion, output captured as text."""
    return subprocess.run(argv, env=env, capture_output=True, text=True, timeout=timeout)


def _sigint_default() -> None:
    # As a foreground command gets it: a suite run as a shell's background job would
    # otherwise start `l2f sim` with SIGINT ignored, and Ctrl-C would not reach it.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(args, env) -> subprocess.Popen:
    return subprocess.Popen(
        SIM + args,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        preexec_fn=_sigint_default,
    )


def _wait_for_nodes(proc, expected: int, timeout_s: float = 60.0) -> tuple[list[str], set]:
    """Read output until the node processes run; their pids."""
    lines = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        lines.append(line)
        if "node processes started" in line or not line:
            break
    kids = set()
    while time.monotonic() < deadline:
        kids = {p for p in _descendants(proc.pid) if "--ros-args" in _cmdline(p)}
        if len(kids) >= expected:
            break
        time.sleep(0.1)
    return lines, kids


def _wait_for_flight(out: Path, timeout_s: float = 60.0) -> None:
    """Until the simulator's clock runs (its log says so)."""
    log = out / "logs" / "simulator.log"
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if log.is_file() and "clock started" in log.read_text(errors="replace"):
            return
        time.sleep(0.1)
    raise AssertionError(f"the simulator did not start within {timeout_s} s")


@pytest.mark.slow
def test_headon_without_deconfliction_conflicts_and_replays(tmp_path, ros_env, rclpy_context):
    out = tmp_path / "run"
    t0 = time.monotonic()
    done = _run(
        # Real time: the per-UAS nodes' 10 Hz timers run on /clock and must keep up even on
        # a loaded machine (as fast as possible, they miss look-ahead cycles there).
        SIM + ["headon_2uas", "--no-deconfliction", "--real-time-factor", "1", "--out", str(out)],
        ros_env,
        timeout=240,
    )
    wall = time.monotonic() - t0
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.strip().splitlines()[-1] == str(out)
    report = json.loads((out / "report.json").read_text())
    assert report["outcome"] == "completed" and report["orphans"] == []
    assert not _alive(report["pids"])
    m = report["metrics"]
    # The independent plans conflict (Definition 1) and nobody deconflicts: the flown
    # separation falls below delta, and the head-on vehicles touch.
    assert report["plan"]["conflicts"] == [[1, 2]]
    assert m["min_separation_m"] < report["delta_m"] == 0.1
    assert m["pairs"][0]["samples_below_delta"] >= 1
    assert len(m["collisions"]) >= 1
    assert all({c["uas_a"], c["uas_b"]} == {1, 2} for c in m["collisions"])
    assert m["event_counts"]["collision"] == len(m["collisions"])
    # Odometry at 40 Hz of simulated time over the whole 6 s run, in the REP-105 frames.
    assert m["sim_time_s"] == pytest.approx(report["sim_duration_s"])
    assert all(v["odom_samples"] >= 0.9 * 40 * 6 for v in m["vehicles"])
    # Lockstep: run faster than real time, every 10 Hz setpoint still arrived in its period.
    sim = m["timing"]["simulator"]
    # Lockstep: a setpoint later than the lock timeout (wall clock, a loaded machine) lets
    # the simulator step on; it must stay the exception.
    assert sim["real_time_factor"] > 0.8 and sim["late_steps"] <= 3
    assert all(59 <= n <= 61 for n in sim["received_setpoints"].values()), sim
    store = l2f_typestore()
    odom = next(iter(read_bag(out / "bag", store, ["/uas_2/odom"]))).msg
    assert (odom.header.frame_id, odom.child_frame_id) == ("map", "uas_2/base_link")
    assert m["lookahead_counts"] and m["event_counts"].get("conflict_detected", 0) >= 1
    # The publishers' QoS are in metadata.yaml: plans latched, odometry best effort.
    offered = bag_offered_qos(out / "bag")
    assert [q.durability.name for q in offered["/uas_1/plan"]] == ["TRANSIENT_LOCAL"]
    assert [q.reliability.name for q in offered["/uas_1/odom"]] == ["BEST_EFFORT"]
    print(f"sim wall time {wall:.1f} s; metrics {m['min_separation_m']:.3f} m")

    # Replay over DDS into a second recorder: the same metrics.
    recorder = BagRecorder(
        str(tmp_path / "replayed"), context=rclpy_context, discovery_period_s=0.2
    )
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(recorder)
    player = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "l2f_sim.bag_cli",
            "replay",
            str(out / "bag"),
            "--wait-subscribers",
            "1",
            "--wait-timeout",
            "20",
        ],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    deadline = time.monotonic() + 90
    while player.poll() is None and time.monotonic() < deadline:
        record_for(executor, recorder, 0.1)
    record_for(executor, recorder, 0.5)
    recorder.destroy_node()
    text = player.stdout.read()
    assert player.returncode == 0, text
    original = analyze_bag(out / "bag", typestore=store)
    replayed = analyze_bag(tmp_path / "replayed", typestore=store)
    assert replayed.comparable() == original.comparable()
    # ./l2f bag analyze on the replayed bag: the same metrics as JSON, and the figure.
    done = _run(
        [sys.executable, "-m", "l2f_sim.bag_cli", "analyze", str(tmp_path / "replayed")],
        ros_env,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    written = json.loads((tmp_path / "analysis.json").read_text())
    assert written["min_separation_m"] == original.min_separation_m
    png = (tmp_path / "analysis.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000


def test_a_node_crash_stops_the_run_naming_it(tmp_path, ros_env):
    out = tmp_path / "run"
    proc = _start(
        [
            "headon_2uas",
            "--no-deconfliction",
            "--real-time-factor",
            "1",
            "--no-conflict-detection",
            "--out",
            str(out),
        ],
        ros_env,
    )
    try:
        _, kids = _wait_for_nodes(proc, expected=5)
        victim = [
            p
            for p in kids
            if "plan_follower_node" in _cmdline(p) and "__ns:=/uas_2" in _cmdline(p)
        ]
        assert len(victim) == 1, [_cmdline(p) for p in kids]
        _wait_for_flight(out)
        time.sleep(1.0)
        os.kill(victim[0], signal.SIGKILL)
        rest, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, rest
    assert "node uas_2/plan_follower_node exited with code -9" in rest
    assert rest.strip().splitlines()[-1] == str(out)
    assert not _alive(kids)
    report = json.loads((out / "report.json").read_text())
    assert report["outcome"] == "node_exited"
    # The bag is closed and readable: odometry up to the crash.
    store = l2f_typestore()
    odom = [m for m in read_bag(out / "bag", store, ["/uas_1/odom"])]
    assert len(odom) > 20


def test_ctrl_c_stops_every_process(tmp_path, ros_env):
    out = tmp_path / "run"
    proc = _start(
        ["crossing_2uas", "--no-deconfliction", "--real-time-factor", "1", "--out", str(out)],
        ros_env,
    )
    try:
        _, kids = _wait_for_nodes(proc, expected=9)
        assert len(kids) == 9  # simulator, service, viz, 2 x (planner, broadcast, follower)
        _wait_for_flight(out)
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        rest, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, rest
    assert "interrupted" in rest
    assert not _alive(kids), [_cmdline(p) for p in _alive(kids)]
    report = json.loads((out / "report.json").read_text())
    assert report["outcome"] == "interrupted" and report["orphans"] == []
    assert (out / "bag" / "metadata.yaml").is_file()


def test_launcher_killed_outright_takes_every_node_with_it(tmp_path, ros_env):
    # SIGKILL gives the launcher no clean-up at all: the nodes must go by themselves
    # (PR_SET_PDEATHSIG), not stay behind as orphans flying nothing.
    out = tmp_path / "run"
    proc = _start(
        ["crossing_2uas", "--no-deconfliction", "--real-time-factor", "1", "--out", str(out)],
        ros_env,
    )
    try:
        _, kids = _wait_for_nodes(proc, expected=9)
        assert len(kids) == 9
        _wait_for_flight(out)
        # The recorder puts its messages on disk every second; 3.5 s of a 6 s flight
        # leave at least 2 s on disk (2.5 s can leave as little as 1.8 s).
        time.sleep(3.5)
        proc.kill()
        proc.wait(timeout=10)
        deadline = time.monotonic() + 10.0
        while _alive(kids) and time.monotonic() < deadline:
            time.sleep(0.1)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert not _alive(kids), [_cmdline(p) for p in _alive(kids)]
    # The recorder died with the launcher: its bag is recovered up to the last flush.
    from l2f_sim.bag import recover_bag

    counts = recover_bag(out / "bag", tmp_path / "recovered")
    assert counts.get("/uas_1/odom", 0) > 20 and counts.get("/clock", 0) > 20


@pytest.mark.slow
def test_headon_with_deconfliction_is_separated(tmp_path, ros_env):
    from l2f_sim.fleet import CA_MPC, executable_installed

    if not executable_installed(*CA_MPC):
        pytest.skip("l2f_deconflict's ca_mpc_node is not installed")
    out = tmp_path / "run"
    done = _run(
        SIM + ["headon_2uas", "--real-time-factor", "1", "--out", str(out)],
        ros_env,
        timeout=240,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["ca_mpc_active"] and report["plan"]["conflicts"] == [[1, 2]]
    m = report["metrics"]
    assert m["event_counts"].get("resolved", 0) >= 1
    assert m["min_separation_m"] >= report["delta_m"]
    assert m["collisions"] == []
    # Where the CPU went over the flight: every process of the run, over its wall time.
    cpu = report["process_cpu"]
    assert set(cpu["cpu_s"]) == set(report["nodes"]) | {"l2f sim (recorder)"}
    assert cpu["window_s"] == pytest.approx(m["timing"]["simulator"]["wall_time_s"], abs=0.5)
    assert cpu["cores"]["simulator"] > 0.02 and cpu["cores"]["uas_1/ca_mpc_node"] > 0.01
    assert 0.0 < cpu["total_cores"] <= os.cpu_count() + 0.1
    assert "CPU over the flight's" in done.stdout
    # The bag holds the fleet's topics from their first message: each UAS' first
    # look-ahead, intended trajectory and setpoint are those of its first cycle (0.1 s).
    firsts = {}
    for rec in read_bag(out / "bag", l2f_typestore()):
        if rec.topic == "/l2f/lookahead":
            key = ("lookahead", rec.msg.uas_id)
        elif rec.topic.endswith(("/intended", "/setpoint")):
            key = (rec.topic.rsplit("/", 1)[1], rec.topic.split("/")[1])
        else:
            continue
        stamp = rec.msg.header.stamp.sec + 1e-9 * rec.msg.header.stamp.nanosec
        firsts[key] = min(firsts.get(key, stamp), stamp)
    assert len(firsts) == 6 and max(firsts.values()) <= 0.1 + 1e-6, firsts
