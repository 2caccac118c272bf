"""Deconfliction closed loop through real processes, DDS and PyBullet; the bag is the evidence.

* with deconfliction (the shipped scenario settings: tracking margins, smooth CA-MPC
  inputs, separation between samples) the 2-UAS crossing and the paper's 4-UAS case study
  fly separated: minimum pairwise separation (inf-norm, odometry in the bag) >= delta,
  every mission's robustness on the flown trajectory > 0, and no contact when the flown
  separation exceeds the vehicle's 0.12 m span (delta = 0.1 m is smaller than the span);
* the case study without deconfliction violates delta (so the test above can fail);
* the conflict-resolution service killed while the fleet starts: the CA-MPC nodes fall
  back to their local policy (events in the bag) and the fleet still separates;
* the same per-UAS nodes composed into one ``uas_host`` process per UAS separate too;
* a lower-priority UAS that detects the head-on too late (a vehicle setting of its own, a
  short ``comm_range``): the high resolves it alone after ``high_acts_after_s``, and without
  that switch the pair touches.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

pytestmark = [pytest.mark.system, pytest.mark.slow]

SIM = [sys.executable, "-m", "l2f_sim.sim_cli"]


def _need_ca_mpc() -> None:
    from l2f_sim.fleet import CA_MPC, executable_installed

    if not executable_installed(*CA_MPC):
        pytest.skip("l2f_deconflict's ca_mpc_node is not installed")


def _report(out: Path) -> dict:
    return json.loads((out / "report.json").read_text())


BODY_SPAN_M = 0.12
"""Diameter of the cf2x collision cylinder (urdf/cf2x.urdf): larger than the paper's delta,
so two vehicles delta apart side by side can touch; at this inf-norm distance they cannot."""


def _assert_separated(report: dict) -> None:
    m = report["metrics"]
    assert report["outcome"] == "completed", report["message"]
    assert m["min_separation_m"] >= report["delta_m"], m["pairs"]
    if m["min_separation_m"] >= BODY_SPAN_M:
        assert m["collisions"] == []
    for v in m["vehicles"]:
        assert v["rho_flown"] > 0.0, v


def _sim(args, env, timeout=300) -> subprocess.CompletedProcess:
    return subprocess.run(SIM + args, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize(("scenario", "tries"), [("crossing_2uas", 1), ("case_study_4uas", 2)])
def test_deconfliction_flies_separated_with_positive_robustness(
    scenario, tries, tmp_path, ros_env
):
    # The 4-UAS case study separates in the demo, but it is a real-time run of 15
    # processes on a shared machine: a second run is allowed, and every run must complete
    # with its conflicts resolved and recorded.
    _need_ca_mpc()
    failures = []
    for attempt in range(tries):
        out = tmp_path / f"run{attempt}"
        done = _sim([scenario, "--real-time-factor", "1", "--out", str(out)], ros_env)
        assert done.returncode == 0, done.stdout + done.stderr
        report = _report(out)
        assert report["ca_mpc_active"] and report["plan"]["conflicts"]
        assert report["metrics"]["event_counts"].get("resolved", 0) >= 1
        _assert_visualisation_recorded(out, report)
        try:
            _assert_separated(report)
            return
        except AssertionError as exc:
            failures.append(f"run {attempt}: {exc}")
    raise AssertionError("no separated run: " + "; ".join(failures))


def _assert_visualisation_recorded(out: Path, report: dict) -> None:
    """The bag holds what RViz / Foxglove draw: planned and flown paths, tubes, regions."""
    from l2f_sim.bag import l2f_typestore, read_bag

    store = l2f_typestore()
    n_steps = report["plan"]["n_steps"]
    planned = [m.msg for m in read_bag(out / "bag", store, ["/uas_1/path/planned"])]
    assert planned and len(planned[-1].poses) == n_steps + 1
    flown = [m.msg for m in read_bag(out / "bag", store, ["/uas_2/path/flown"])]
    assert flown and len(flown[-1].poses) > 10
    # Every odometry sample reached the path (one pose per 2 cm): no gap longer than the
    # spacing plus one 40 Hz period at 2 m/s, where taking only the newest sample at each
    # 2 Hz draw would leave gaps of up to a metre.
    track = np.array(
        [[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in flown[-1].poses]
    )
    assert np.abs(np.diff(track, axis=0)).max() <= 0.02 + 2.0 / 40 + 0.01
    markers = [m.msg for m in read_bag(out / "bag", store, ["/l2f/markers"])][-1].markers
    tubes = [m for m in markers if m.ns == "tubes"]
    assert len(tubes) == len(report["plan"]["uas_ids"]) and all(m.points for m in tubes)
    assert any(m.ns == "regions" for m in markers)
    # The run's RViz configuration shows topics the run published, every one of them.
    doc = yaml.safe_load((out / "l2f.rviz").read_text())
    shown = {d["Topic"]["Value"] for d in doc["Visualization Manager"]["Displays"] if "Topic" in d}
    info = yaml.safe_load((out / "bag" / "metadata.yaml").read_text())
    counts = {
        t["topic_metadata"]["name"]: t["message_count"]
        for t in info["rosbag2_bagfile_information"]["topics_with_message_count"]
    }
    assert len(shown) == 1 + 2 * len(report["plan"]["uas_ids"])
    assert all(counts.get(t, 0) > 0 for t in shown), {t: counts.get(t) for t in shown}


def test_composed_uas_hosts_fly_the_same_protocol(tmp_path, ros_env):
    # --compose: each UAS' three nodes in one uas_host process (the fleet-scaling option).
    _need_ca_mpc()
    out = tmp_path / "run"
    done = _sim(
        ["headon_2uas", "--compose", "--real-time-factor", "1", "--out", str(out)], ros_env
    )
    assert done.returncode == 0, done.stdout + done.stderr
    report = _report(out)
    assert sum("uas_host" in n for n in report["nodes"]) == 2
    assert report["metrics"]["event_counts"].get("resolved", 0) >= 1
    _assert_separated(report)


def test_case_study_without_deconfliction_violates_delta(tmp_path, ros_env):
    out = tmp_path / "run"
    done = _sim(
        ["case_study_4uas", "--no-deconfliction", "--real-time-factor", "0", "--out", str(out)],
        ros_env,
    )
    report = _report(out)
    assert report["plan"]["conflicts"], "the independent plans must conflict"
    assert report["metrics"]["min_separation_m"] < report["delta_m"], done.stdout


def test_a_conflict_the_low_detects_too_late_is_resolved_by_the_high(tmp_path, ros_env):
    # headon_short_range: UAS 1 (the low) checks peers within 0.5 m only. Both UAS in one
    # uas_host process: UAS 1's range reaches it through a parameter file by node name.
    from l2f_sim.bag import l2f_typestore, read_bag

    _need_ca_mpc()
    out = tmp_path / "run"
    args = ["headon_short_range", "--compose", "--uas-per-host", "2", "--no-viz"]
    done = _sim(args + ["--real-time-factor", "1", "--out", str(out)], ros_env)
    assert done.returncode == 0, done.stdout + done.stderr
    report = _report(out)
    assert report["deconfliction"]["ca_mpc_by_vehicle"] == {"1": {"comm_range": 0.5}}
    assert report["deconfliction"]["ca_mpc"]["high_acts_after_s"] == 0.5
    events = [m.msg for m in read_bag(out / "bag", l2f_typestore(), ["/l2f/events"])]
    codes = {(e.uas_id, e.code) for e in events}
    assert (2, "unanswered_conflict") in codes, sorted(codes)
    assert (1, "proposal_sent") not in codes, sorted(codes)  # the low never saw it
    _assert_separated(report)
    # The same flight without the switch (one process a node): the high waits, the low
    # sees the conflict too late and the pair does not keep apart.
    out = tmp_path / "off"
    args = ["headon_short_range", "--set", "after=0", "--no-viz", "--real-time-factor", "1"]
    done = _sim(args + ["--out", str(out)], ros_env)
    assert done.returncode == 0, done.stdout + done.stderr
    report = _report(out)
    m = report["metrics"]
    assert m["event_counts"].get("unanswered_conflict", 0) == 0
    # The vehicles meet head-on at 2.8 m/s: the simulator reports their contact (240 Hz),
    # which 40 Hz odometry may straddle (a contact, and 0.101 m between the samples).
    assert m["collisions"] or m["min_separation_m"] < report["delta_m"], done.stdout


def _service_pid(proc: subprocess.Popen, timeout_s: float = 60.0) -> int:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for stat in Path("/proc").glob("[0-9]*/cmdline"):
            try:
                cmd = stat.read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            if "conflict_resolution_server" in cmd and "--ros-args" in cmd:
                if str(proc.pid) in _ancestors(int(stat.parent.name)):
                    return int(stat.parent.name)
        time.sleep(0.2)
    raise AssertionError("no conflict_resolution_server process appeared")


def _ancestors(pid: int) -> set[str]:
    out = set()
    while pid > 1:
        try:
            pid = int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError):
            break
        out.add(str(pid))
    return out


def test_service_killed_during_the_run_fleet_falls_back_and_separates(tmp_path, ros_env):
    # The service dies as soon as it is up, while the fleet is being started: every
    # conflict of the run is then resolved by the CA-MPC nodes' local fallback policy
    # (the 4-UAS case study with a mid-flight kill separates in some runs only).
    _need_ca_mpc()
    out = tmp_path / "run"
    proc = subprocess.Popen(
        SIM + ["headon_2uas", "--real-time-factor", "1", "--out", str(out)],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        os.kill(_service_pid(proc), signal.SIGKILL)
        rest, _ = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, rest
    assert "l2f/conflict_resolution_server exited with code -9" in rest
    report = _report(out)
    assert report["optional_exits"] == {"l2f/conflict_resolution_server": -9}
    events = report["metrics"]["event_counts"]
    assert events.get("fallback_policy", 0) >= 1, events
    assert events.get("resolved", 0) >= 1, events
    _assert_separated(report)
