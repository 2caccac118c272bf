"""Algorithm 1 between real processes over DDS: two UAS head-on, recorded into a bag.

Per UAS a planner_node, a trajectory_broadcast_node and a ca_mpc_node, plus the shared
conflict_resolution_server, each a separate process on a private ROS domain; this test
process records every /l2f and /uas_ topic into a rosbag2 (MCAP) directory and asserts on
what the bag holds: the exchanges (proposal + outcome), the look-aheads each UAS flew,
and the events. A second test kills the conflict-resolution service while the fleet runs
and checks that the fallback policy still separates the pair.
"""

from __future__ import annotations

import os
import signal
import time
from dataclasses import replace

import numpy as np
import pytest
from l2f_interfaces.msg import LookAhead, MissionPlan
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from l2f_core.geometry import separation_inf
from l2f_core.min_jerk import rest_to_rest
from l2f_core.ros.qos import LATCHED_QOS, LOOKAHEAD_QOS
from l2f_deconflict.nodes.conversions import lookahead_tube_centers
from l2f_deconflict.protocol import PlanGrid, on_grid
from l2f_sim.bag import l2f_typestore, read_bag
from l2f_sim.fleet import FleetConfig, fleet_node_specs
from l2f_sim.launcher import NodeSpec, ProcessGroup
from l2f_sim.nodes.bag_recorder import BagRecorder

pytestmark = pytest.mark.system

DT = 0.1
DELTA = 0.1
RHO = (0.06, 0.07)
TOL = 1e-6  # tube tolerance of the core (solver round-off)


def _headon_plan(path) -> None:
    """Two UAS flying head-on along x for 6 s, meeting in the middle (as test_dds_graph)."""
    p1, v1 = rest_to_rest([0.0, 0.0, 1.0], [2.0, 0.02, 1.0], 6.0, DT)
    p2, v2 = rest_to_rest([2.0, 0.0, 1.0], [0.0, -0.02, 1.0], 6.0, DT)
    np.savez(
        path,
        dt=np.float64(DT),
        uas_ids=np.array([1, 2], dtype=np.int64),
        positions=np.stack([p1, p2]),
        velocities=np.stack([v1, v2]),
        rho=np.array(RHO),
        plan_time_s=np.zeros(2),
    )


def _specs(plan_file: str) -> list[NodeSpec]:
    specs = fleet_node_specs(plan_file, [1, 2], FleetConfig(policy="greedy", delta=DELTA))
    specs = [s for s in specs if s.executable != "ca_mpc_node"]  # ours, with our settings
    for uas in (1, 2):
        specs.append(
            NodeSpec(
                "l2f_deconflict",
                "ca_mpc_node",
                f"/uas_{uas}",
                {"uas_id": uas, "delta": DELTA, "horizon_steps": 40, "service_timeout_s": 0.05},
            )
        )
    return specs


def _xyz(points) -> np.ndarray:
    return np.array([[p.x, p.y, p.z] for p in points], dtype=float).reshape(-1, 3)


def _steps(flat) -> np.ndarray:
    """A LookAhead trajectory field (flat row-major float64[]) as (N+1, 3)."""
    return np.asarray(flat, dtype=float).reshape(-1, 3)


def _sec(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class _Probe:
    """Live view of the fleet (plans and look-aheads) beside the bag recorder."""

    def __init__(self, context, bag_path):
        self.node = Node("protocol_probe", context=context)
        self.recorder = BagRecorder(str(bag_path), context=context, discovery_period_s=0.5)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.recorder)
        self.plans: dict[int, MissionPlan] = {}
        self.relayed: set[int] = set()
        for uas in (1, 2):
            self.node.create_subscription(
                MissionPlan,
                f"/uas_{uas}/plan",
                lambda m: self.plans.__setitem__(m.uas_id, m),
                LATCHED_QOS,
            )
        self.node.create_subscription(LookAhead, "/l2f/lookahead", self._on_la, LOOKAHEAD_QOS)

    def _on_la(self, msg):
        # A CA-MPC node's look-ahead, forwarded: it starts on the grid; the broadcast
        # node's own cuts of the plan start off it (the plan's start is off the grid).
        if on_grid(_sec(msg.t0), DT) is not None:
            self.relayed.add(msg.uas_id)

    def fleet_up(self) -> bool:
        """Every node but the planners is on the graph and its outputs are recorded."""
        n = self.node
        return (
            n.count_services("/l2f/resolve_conflict") == 1
            and n.count_subscribers("/uas_1/plan") == n.count_subscribers("/uas_2/plan") == 3
            and self.recorder.matched_publishers("/l2f/resolution/proposal") == 2
            and self.recorder.matched_publishers("/l2f/resolution/outcome") == 2
            and self.recorder.matched_publishers("/l2f/events") >= 4
        )

    def now(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9

    def spin_until(self, predicate, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)
            self.recorder.drain()  # its subscriptions are polled, not spun
            if predicate():
                return True
        return False

    def close(self):
        self.recorder.destroy_node()
        self.node.destroy_node()


def _plan_grid(plan) -> PlanGrid:
    states = np.hstack([_xyz(plan.positions), _xyz(plan.velocities)])
    return PlanGrid(_sec(plan.t0), plan.dt, states, plan.rho, DT)


def _check_bag(bag_path, grids: dict[int, PlanGrid]) -> dict:
    """Assertions common to both tests; returns what they need."""
    store = l2f_typestore()
    msgs = list(read_bag(bag_path, store))
    by_topic: dict[str, list] = {}
    for m in msgs:
        by_topic.setdefault(m.topic, []).append(m.msg)
    proposals = by_topic.get("/l2f/resolution/proposal", [])
    outcomes = {
        (o.from_uas, o.exchange_id): o for o in by_topic.get("/l2f/resolution/outcome", [])
    }
    events = by_topic.get("/l2f/events", [])
    assert proposals, "no proposal recorded; events: " + str(
        [(round(_sec(e.header.stamp), 2), e.uas_id, e.code, e.detail) for e in events]
    )

    # Every exchange: low 1 -> high 2 (the priority rule), and the adopted pair (the low's
    # revision, the high's answer) is separated at every step and inside both tubes.
    answered = 0
    for p in proposals:
        assert (p.from_uas, p.to_uas) == (1, 2)
        o = outcomes.get((2, p.exchange_id))
        if o is None or o.outcome == 4:  # no answer / REJECTED: the low resolves alone
            continue
        answered += 1
        assert _sec(o.apply_at) == pytest.approx(_sec(p.apply_at), abs=1e-9)
        k_a = on_grid(_sec(p.apply_at), DT)
        assert k_a is not None
        ks = np.arange(k_a, k_a + 41)
        x1, x2 = _steps(p.revised.positions), _steps(o.revised.positions)
        assert x1.shape == x2.shape == (41, 3)
        if o.outcome != 3:  # not FAILED
            assert np.min(separation_inf(x1, x2)) >= DELTA
        for uas, x, la in ((1, x1, p.revised), (2, x2, o.revised)):
            plan = grids[uas]
            np.testing.assert_allclose(  # float32 on the wire
                lookahead_tube_centers(la), plan.at_steps(ks)[:, 0:3], atol=1e-5
            )
            assert np.max(np.abs(x - plan.at_steps(ks)[:, 0:3])) <= plan.rho + TOL
    assert answered >= 1

    # What was flown: step 0 of each CA-MPC look-ahead is the intended state at that step.
    flown: dict[int, dict[int, np.ndarray]] = {1: {}, 2: {}}
    for la in by_topic.get("/l2f/lookahead", []):
        k = on_grid(_sec(la.t0), DT)
        if k is not None:  # a CA-MPC node's (see _Probe._on_la)
            flown[la.uas_id][k] = _steps(la.positions)[0]
    common = sorted(set(flown[1]) & set(flown[2]))
    last = min(g.k_hi for g in grids.values())
    assert len([k for k in common if k <= last]) > 40, "too few steps flown by both UAS"
    p1 = np.array([flown[1][k] for k in common])
    p2 = np.array([flown[2][k] for k in common])
    assert np.min(separation_inf(p1, p2)) >= DELTA
    for uas in (1, 2):
        ks = np.array(sorted(flown[uas]))
        p = np.array([flown[uas][k] for k in ks])
        assert np.max(np.abs(p - grids[uas].at_steps(ks)[:, 0:3])) <= grids[uas].rho + TOL
    # Not vacuous: the plans themselves conflict.
    ks = np.arange(min(common), max(common) + 1)
    assert (
        np.min(separation_inf(grids[1].at_steps(ks)[:, 0:3], grids[2].at_steps(ks)[:, 0:3]))
        < DELTA
    )
    return {"events": events, "proposals": proposals, "outcomes": outcomes}


def _fly(tmp_path, ros_env, rclpy_context, lead_s: float, kill_service: bool):
    """Start every node but the planners, wait until they are up, then the planners with
    one start time ``lead_s`` ahead (slow process start-up must not eat the lead)."""
    _headon_plan(tmp_path / "plan.npz")
    specs = _specs(str(tmp_path / "plan.npz"))
    planners = [s for s in specs if s.executable == "planner_node"]
    probe = _Probe(rclpy_context, tmp_path / "bag")
    killed_at = None
    try:
        with ProcessGroup(env=ros_env, log_dir=tmp_path / "logs") as group:
            others = [s for s in specs if s not in planners]
            procs = {s.executable + s.namespace: group.start(s) for s in others}
            assert probe.spin_until(probe.fleet_up, 60.0), f"exited {group.check()}"
            start = probe.now() + lead_s
            if on_grid(start, DT) is not None:
                start += DT / 2  # see _Probe._on_la
            for s in planners:
                group.start(replace(s, parameters={**s.parameters, "start_time_s": start}))
            assert probe.spin_until(
                lambda: len(probe.plans) == 2 and probe.relayed == {1, 2}, 40.0
            ), f"plans {sorted(probe.plans)}, relayed {probe.relayed}; exited {group.check()}"
            assert all(_sec(m.t0) == pytest.approx(start) for m in probe.plans.values())
            grids = {u: _plan_grid(m) for u, m in probe.plans.items()}
            if kill_service:
                assert probe.recorder.counts.get("/l2f/resolution/proposal", 0) == 0, (
                    "the exchange started before the service could be killed"
                )
                server = procs["conflict_resolution_server/l2f"]
                os.killpg(server.pid, signal.SIGKILL)  # a crash, not a clean shutdown
                server.wait(timeout=5.0)
                killed_at = probe.now()
            end = max(g.k_hi for g in grids.values()) * DT + 1.0
            assert probe.spin_until(lambda: probe.now() > end, end - probe.now() + 5.0)
            exited = group.check()
            expected = (
                [("l2f/conflict_resolution_server", -signal.SIGKILL)] if kill_service else []
            )
            assert exited == expected, f"node processes exited: {exited}"
    finally:
        probe.close()
    return _check_bag(tmp_path / "bag", grids), killed_at


def test_two_uas_resolve_headon_conflict_over_dds(tmp_path, ros_env, rclpy_context):
    got, _ = _fly(tmp_path, ros_env, rclpy_context, lead_s=5.0, kill_service=False)
    codes = [(e.uas_id, e.code) for e in got["events"]]
    assert (1, "proposal_sent") in codes and (2, "resolved") in codes and (1, "resolved") in codes
    assert (1, "decisions") in codes or (1, "fallback_policy") in codes
    # The first exchange must resolve the conflict. Later re-check exchanges may end in
    # Algorithm 1's Fail (it is not complete; the pair then keeps its least-slack revision
    # and retries): what must hold throughout is the flown separation, checked in _check_bag.
    ends = [
        (e.code, e.detail)
        for e in got["events"]
        if e.uas_id == 1 and e.code in ("resolved", "resolution_failed")
    ]
    assert ends and ends[0][0] == "resolved", ends


def test_killed_service_falls_back_and_still_separates(tmp_path, ros_env, rclpy_context):
    got, killed_at = _fly(tmp_path, ros_env, rclpy_context, lead_s=6.0, kill_service=True)
    # (Before the CA-MPC nodes relay, the broadcast nodes may have asked the live service
    # for decisions in monitor mode: only what came after the kill counts here.)
    events = [e for e in got["events"] if _sec(e.header.stamp) > killed_at]
    fallbacks = [e for e in events if e.code == "fallback_policy"]
    assert fallbacks and all(e.uas_id == 1 and e.level == 1 for e in fallbacks)
    assert len(fallbacks) >= len(got["proposals"])  # every exchange fell back, logged
    assert all(p.policy == "greedy" for p in got["proposals"])
    assert not any(e.code == "decisions" and e.uas_id == 1 for e in events)
