"""Bag metrics against analytic flights written into a real rosbag2 (MCAP) directory."""

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from l2f_sim.analysis import analyze_bag, format_metrics
from l2f_sim.bag import BagWriter, changed_definitions, l2f_typestore, recover_bag
from l2f_sim.bag_cli import main as bag_main
from l2f_sim.scenario import SCENARIO_DIR

MISSION = SCENARIO_DIR.parent.parent / "l2f_planner" / "missions" / "headon_2uas.yaml"
NS = 1_000_000_000


@pytest.fixture(scope="module")
def store():
    return l2f_typestore()


def _time(store, ns):
    return store.types["builtin_interfaces/msg/Time"](sec=ns // NS, nanosec=ns % NS)


def _odom(store, ns, uas, p):
    T = store.types
    header = T["std_msgs/msg/Header"](stamp=_time(store, ns), frame_id="map")
    point = T["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2])
    quat = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
    pose = T["geometry_msgs/msg/PoseWithCovariance"](
        pose=T["geometry_msgs/msg/Pose"](position=point, orientation=quat), covariance=np.zeros(36)
    )
    zero = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    twist = T["geometry_msgs/msg/TwistWithCovariance"](
        twist=T["geometry_msgs/msg/Twist"](linear=zero, angular=zero), covariance=np.zeros(36)
    )
    return T["nav_msgs/msg/Odometry"](
        header=header, child_frame_id=f"uas_{uas}/base_link", pose=pose, twist=twist
    )


def _event(store, ns, code, uas=0, peer=0, value=0.0, detail=""):
    T = store.types
    header = T["std_msgs/msg/Header"](stamp=_time(store, ns), frame_id="map")
    return T["l2f_interfaces/msg/Event"](
        header=header, uas_id=uas, peer_id=peer, level=0, code=code, detail=detail, value=value
    )


def _plan(store, uas, t0_ns, positions, rho):
    T = store.types
    header = T["std_msgs/msg/Header"](stamp=_time(store, 0), frame_id="map")
    pts = [T["geometry_msgs/msg/Point"](x=a, y=b, z=c) for a, b, c in positions]
    vel = [T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0) for _ in positions]
    return T["l2f_interfaces/msg/MissionPlan"](
        header=header,
        uas_id=uas,
        t0=_time(store, t0_ns),
        dt=0.1,
        rho=rho,
        satisfied=True,
        plan_time_s=0.0,
        planner_status="x",
        positions=pts,
        velocities=vel,
    )


def _x1(t):
    """UAS 1 flies x from -1.5 to 1.5 between t = 1 and 5 s (uniformly)."""
    return -1.5 + 0.75 * np.clip(t - 1.0, 0.0, 4.0)


def _write(store, path, rx_offset_ns=0, with_info=True):
    mission_doc = yaml.safe_load(MISSION.read_text())
    with BagWriter(path, store) as bag:
        for topic, kind in (
            ("/uas_1/odom", "nav_msgs/msg/Odometry"),
            ("/uas_2/odom", "nav_msgs/msg/Odometry"),
            ("/uas_1/plan", "l2f_interfaces/msg/MissionPlan"),
            ("/l2f/events", "l2f_interfaces/msg/Event"),
        ):
            bag.add_topic(topic, kind)

        def put(topic, ns, msg):
            data = store.serialize_cdr(msg, msg.__msgtype__)
            bag.write(topic, ns + rx_offset_ns, data)

        if with_info:
            info = {"delta": 0.1, "mission": mission_doc}
            put("/l2f/events", 0, _event(store, 0, "sim_started", detail=json.dumps(info)))
        k_plan = np.arange(41)
        plan_pos = np.column_stack([_x1(1.0 + 0.1 * k_plan), 0 * k_plan, 1.0 + 0 * k_plan])
        put("/uas_1/plan", 1, _plan(store, 1, NS, plan_pos, 0.2))
        for k in range(241):  # 40 Hz for 6 s
            ns = k * 25_000_000
            t = ns / NS
            x = _x1(t)
            put("/uas_1/odom", ns, _odom(store, ns, 1, (x, 0.0, 1.0)))
            if k != 100:  # one sample of UAS 2 lost: that instant has no pair
                put("/uas_2/odom", ns, _odom(store, ns, 2, (-x, 0.05, 1.0)))
        put("/l2f/events", 3 * NS, _event(store, 3 * NS, "collision", 1, 2, 0.002))
        put("/l2f/events", 3 * NS, _event(store, 3 * NS, "conflict_detected", 1, 2))
        for value, held in ((0.02, ""), (0.04, "12.5"), (0.03, "0.0")):  # the last took two
            detail = f"exchange 0x1: (held in the host {held} ms, decisions ...)" if held else ""
            put(
                "/l2f/events",
                3 * NS,
                _event(store, 3 * NS, "resolution_latency", 1, 2, value, detail),
            )
        for value in (0.02, 0.09):
            put("/l2f/events", 3 * NS, _event(store, 3 * NS, "conflict_duration", 1, 2, value))


def test_metrics_of_an_analytic_head_on(tmp_path, store):
    _write(store, tmp_path / "bag")
    m = analyze_bag(tmp_path / "bag", typestore=store)
    assert m.delta == 0.1  # from the recorded run info
    (pair,) = m.pairs
    # |x1 - x2| = 1.5 |t - 3| and the y offset 0.05: min 0.05 at t = 3 s.
    assert pair.min_separation_m == pytest.approx(0.05, abs=1e-12)
    assert abs(pair.time_s - 3.0) <= 0.05 / 1.5  # where |x1 - x2| <= 0.05 (a tie)
    assert pair.samples == 240
    # 1.5 |t - 3| < 0.1 for t in (2.933, 3.067): 2.95 ... 3.05 s are 5 samples.
    assert pair.samples_below_delta == 5
    assert pair.min_sampled_separation_m == pytest.approx(0.05, abs=1e-12)
    assert pair.max_sample_gap_s == pytest.approx(0.05)  # UAS 2's lost sample
    assert m.separation_below_delta is True
    assert m.collisions == ({"time_s": 3.0, "uas_a": 1, "uas_b": 2, "penetration_m": 0.002},)
    assert m.event_counts == {
        "collision": 1,
        "conflict_detected": 1,
        "conflict_duration": 2,
        "resolution_latency": 3,
        "sim_started": 1,
    }
    lat, dur = m.resolution_latency_s, m.conflict_duration_s
    assert lat["count"] == 3 and lat["p50"] == pytest.approx(0.03) and lat["max"] == 0.04
    assert lat["p99"] == pytest.approx(np.percentile([0.02, 0.03, 0.04], 99))
    own = m.resolution_latency_after_hold_s  # less what the detail says was held
    assert own["max"] == pytest.approx(0.03) and own["p50"] == pytest.approx(0.0275)
    assert dur["count"] == 2 and dur["p50"] == pytest.approx(0.055) and dur["max"] == 0.09
    assert "conflict duration" in format_metrics(m) and "p50 55.0 ms" in format_metrics(m)
    v1, v2 = m.vehicles
    # Flown = plan: no deviation; reach goal_east (centre x = 1.5): rho = goal half width 0.2
    # (the arena is farther away than that all along).
    assert v1.max_deviation_m == pytest.approx(0.0, abs=1e-12) and v1.within_tube
    assert v1.rho_plan == 0.2 and v1.rho_flown == pytest.approx(0.2, abs=1e-12)
    assert v2.rho_plan is None and v2.odom_samples == 240
    assert v1.min_altitude_m == v2.min_altitude_m == 1.0
    assert m.topic_counts["/uas_1/odom"] == 241 and m.sim_time_s == pytest.approx(6.0)


def test_a_contact_between_two_odometry_samples_is_not_missed(tmp_path, store):
    # Head-on at 2.8 m/s closing, 1 cm apart in y, passing at t = 3.0125 s: midway between
    # two 40 Hz samples, where both read 0.035 m apart in x.
    with BagWriter(tmp_path / "bag", store) as bag:
        for uas in (1, 2):
            bag.add_topic(f"/uas_{uas}/odom", "nav_msgs/msg/Odometry")
        for k in range(241):
            ns = k * 25_000_000
            x = 1.4 * (ns / NS - 3.0125)
            for uas, p in ((1, (x, 0.005, 1.0)), (2, (-x, -0.005, 1.0))):
                msg = _odom(store, ns, uas, p)
                bag.write(f"/uas_{uas}/odom", ns, store.serialize_cdr(msg, msg.__msgtype__))
    m = analyze_bag(tmp_path / "bag", typestore=store)
    (pair,) = m.pairs
    assert pair.min_sampled_separation_m == pytest.approx(0.035, abs=1e-9)
    # The chord: |z| = max(2.8 |t - 3.0125|, 0.01), smallest (0.01) for |t - 3.0125| <= 3.6 ms.
    assert pair.min_separation_m == pytest.approx(0.01, abs=1e-9)
    assert abs(pair.time_s - 3.0125) <= 0.01 / 2.8 + 1e-9
    assert m.min_separation_m == pair.min_separation_m and pair.max_sample_gap_s == 0.025
    assert "0.010 m at t=3.01 s (0.035 m at the samples" in format_metrics(m)


def test_receive_times_do_not_change_the_metrics(tmp_path, store):
    """A replayed bag (same messages, other receive times) has the same metrics."""
    _write(store, tmp_path / "a")
    _write(store, tmp_path / "b", rx_offset_ns=123_456_789_000)
    a, b = (
        analyze_bag(tmp_path / "a", typestore=store),
        analyze_bag(tmp_path / "b", typestore=store),
    )
    assert a.comparable() == b.comparable()


def test_delta_and_mission_arguments(tmp_path, store):
    _write(store, tmp_path / "bag", with_info=False)
    m = analyze_bag(tmp_path / "bag", typestore=store)
    assert m.vehicles[0].rho_flown is None and m.delta == 0.1  # no mission, default delta
    m = analyze_bag(tmp_path / "bag", typestore=store, delta=0.04, mission=MISSION)
    assert m.separation_below_delta is False and m.pairs[0].samples_below_delta == 0
    assert m.vehicles[0].rho_flown == pytest.approx(0.2, abs=1e-12)
    for bad in (float("nan"), -0.1, 0.0):
        with pytest.raises(ValueError, match=r"delta must be a finite number > 0 \[m\], got"):
            analyze_bag(tmp_path / "bag", typestore=store, delta=bad)
    # Another mission's formulas would score the flight with numbers that mean nothing.
    four = MISSION.parent / "case_study_4uas.yaml"
    with pytest.raises(
        ValueError, match=r"its vehicles \[1, 2, 3, 4\] are not the bag's \[1, 2\]"
    ):
        analyze_bag(tmp_path / "bag", typestore=store, mission=four)
    doc = yaml.safe_load(MISSION.read_text()) | {"duration": 3.0}
    doc["uas"] = [
        {**u, "mission": {"always": {"interval": [0, 3], "formula": {"in": "arena"}}}}
        for u in doc["uas"]
    ]
    (tmp_path / "short.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(ValueError, match=r"N 30 are not uas 1's plan's 0.1 s and 40"):
        analyze_bag(tmp_path / "bag", typestore=store, mission=tmp_path / "short.yaml")


def _intended(store, stamp_ns, seq, t0_ns, states, dtype=np.float32):
    T = store.types
    header = T["std_msgs/msg/Header"](stamp=_time(store, stamp_ns), frame_id="map")
    return T["l2f_interfaces/msg/LookAhead"](
        header=header,
        uas_id=1,
        priority=1,
        sequence=seq,
        source=1,
        t0=_time(store, t0_ns),
        dt=0.1,
        rho=0.2,
        validity=0.5,
        positions=np.ascontiguousarray(states[:, 0:3], dtype=dtype).ravel(),
        velocities=np.ascontiguousarray(states[:, 3:6], dtype=dtype).ravel(),
        tube_centers=np.zeros(0, dtype=dtype),
    )


def _write_tracked_flight(store, path, dtype=np.float32):
    """UAS 1 flies x = 0.3 t^2 (constant acceleration: exact under the look-ahead's ZOH).

    Its first look-ahead (sent at 0.5 s, from 0.5 s) is what it flies; the second, sent at
    2 s, holds it 0.01 m higher, and one sent later for a time already covered (stamp
    3.1 s) is not newer for the samples before 3.1 s.
    """

    def states(t0, dz):
        t = t0 + 0.1 * np.arange(41)
        return np.column_stack([0.3 * t**2, 0 * t, 1.0 + dz + 0 * t, 0.6 * t, 0 * t, 0 * t])

    with BagWriter(path, store) as bag:
        bag.add_topic("/uas_1/odom", "nav_msgs/msg/Odometry")
        bag.add_topic("/uas_1/intended", "l2f_interfaces/msg/LookAhead")

        def put(topic, ns, msg):
            bag.write(topic, ns, store.serialize_cdr(msg, msg.__msgtype__))

        for stamp, seq, t0, dz in ((0.5, 1, 0.5, 0.0), (2.0, 2, 2.0, 0.01), (3.1, 3, 1.0, 0.03)):
            ns = int(round(stamp * NS))
            la = _intended(store, ns, seq, int(t0 * NS), states(t0, dz), dtype)
            put("/uas_1/intended", ns, la)
        for k in range(161):  # 40 Hz for 4 s
            ns = k * 25_000_000
            t = ns / NS
            put("/uas_1/odom", ns, _odom(store, ns, 1, (0.3 * t * t, 0.0, 1.0)))


def test_tracking_error_against_the_newest_intended_look_ahead(tmp_path, store):
    path = tmp_path / "bag"
    _write_tracked_flight(store, path)
    m = analyze_bag(path, typestore=store)
    (v,) = m.vehicles
    e = v.intended_tracking_m
    # Samples from 0.5 s: 0.5-1.975 s on the first (error 0), 2.0-3.075 s on the second
    # (0.01 m), 3.1-4.0 s on the third (0.03 m): 60 + 44 + 37 samples.
    assert e["count"] == 141
    assert e["max"] == pytest.approx(0.03, abs=1e-6)  # look-aheads are float32
    assert e["p50"] == pytest.approx(0.01, abs=1e-6)
    assert m.intended_tracking_m == e  # the fleet of one
    assert "vs intended p99 30.0 mm" in format_metrics(m)


def test_a_bag_recorded_with_an_older_message_definition_is_read_with_it(tmp_path, capsys):
    # LookAhead's arrays are float32; a bag of its older float64 form cannot be decoded
    # with the installed definition, but the bag keeps its own.
    share = Path(get_package_share_directory("l2f_interfaces"))
    older = share.joinpath("msg", "LookAhead.msg").read_text().replace("float32[]", "float64[]")
    old_store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for msg in sorted(share.joinpath("msg").glob("*.msg")):
        text = older if msg.stem == "LookAhead" else msg.read_text()
        types.update(get_types_from_msg(text, f"l2f_interfaces/msg/{msg.stem}"))
    old_store.register(types)
    path = tmp_path / "bag"
    _write_tracked_flight(old_store, path, np.float64)
    with pytest.raises(Exception):  # noqa: B017 - rosbags' own deserialisation error
        analyze_bag(path, typestore=l2f_typestore())
    m = analyze_bag(path)  # with the definitions the bag was recorded with
    e = m.vehicles[0].intended_tracking_m
    assert e["count"] == 141 and e["p50"] == pytest.approx(0.01, abs=1e-12)
    assert e["max"] == pytest.approx(0.03, abs=1e-12)  # float64 this time
    # A repair keeps the recorded definitions too.
    recover_bag(path, tmp_path / "recovered")
    assert analyze_bag(tmp_path / "recovered").comparable() == m.comparable()
    # Replayed over DDS its look-aheads would not decode where the installed definition
    # is used: the replay says so (the bag of the installed definitions has nothing to say).
    assert changed_definitions(path) == ["l2f_interfaces/msg/LookAhead"]
    _write_tracked_flight(l2f_typestore(), tmp_path / "current")
    assert changed_definitions(tmp_path / "current") == []
    assert bag_main(["replay", str(path), "--topics", "/uas_1/odom", "--rate", "50"]) == 0
    err = capsys.readouterr().err
    assert "warning: " in err and "holds l2f_interfaces/msg/LookAhead as recorded by" in err
