"""``uas_host --uas-ids``: several UAS in one process share one look-ahead and /clock feed.

Starts one real host process for three UAS on a private ROS domain with ``use_sim_time``
(no simulator: the clock stays at 0, as it does before a run starts) and checks, from
this test process through the DDS graph and the messages received:

* every UAS has its three nodes in its own namespace, and its planner published its own
  plan with ``t0`` on sim time (start delay after 0, not a wall-clock time);
* every UAS' CA-MPC broadcasts its look-ahead through its broadcast node;
* the process holds one subscription to the shared look-ahead topic (not two per UAS)
  and at most two to ``/clock`` (not one per node), and the CA-MPCs still hear their
  peers: after a ``/clock`` tick the look-aheads' ``t0`` follow the published time.
"""

from __future__ import annotations

import numpy as np
import pytest
from l2f_interfaces.msg import LookAhead, MissionPlan
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from rosgraph_msgs.msg import Clock

from l2f_core.min_jerk import rest_to_rest
from l2f_core.ros.qos import LOOKAHEAD_QOS
from l2f_deconflict.nodes.conversions import time_to_seconds
from l2f_sim.launcher import NodeSpec, ProcessGroup

pytestmark = pytest.mark.system

IDS = (1, 2, 3)
START_DELAY = 2.0


def _plan_file(path) -> None:
    legs = [rest_to_rest([0.0, y, 1.0], [2.0, y, 1.0], 4.0, 0.1) for y in (0.0, 0.5, 1.0)]
    np.savez(
        path,
        dt=np.float64(0.1),
        uas_ids=np.array(IDS, dtype=np.int64),
        positions=np.stack([p for p, _ in legs]),
        velocities=np.stack([v for _, v in legs]),
        rho=np.full(3, 0.1),
        plan_time_s=np.zeros(3),
    )


def test_one_host_process_flies_three_uas_on_shared_subscriptions(
    tmp_path, ros_env, rclpy_context, spin_until
):
    _plan_file(tmp_path / "plan.npz")
    spec = NodeSpec(
        "l2f_sim",
        "uas_host",
        "",
        {
            "plan_file": str(tmp_path / "plan.npz"),
            "start_delay_s": START_DELAY,
            "use_sim_time": True,
        },  # fmt: skip
        arguments=("--uas-ids", ",".join(map(str, IDS))),
    )
    probe = Node("uas_host_probe", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(probe)
    plans: dict[int, MissionPlan] = {}
    lookaheads: dict[int, LookAhead] = {}
    latched = QoSProfile(
        depth=1,
        reliability=QoSReliabilityPolicy.RELIABLE,
        durability=QoSDurabilityPolicy.TRANSIENT_LOCAL,
    )
    for uas in IDS:
        probe.create_subscription(
            MissionPlan, f"/uas_{uas}/plan", lambda m, u=uas: plans.__setitem__(u, m), latched
        )
    probe.create_subscription(
        LookAhead, "/l2f/lookahead", lambda m: lookaheads.__setitem__(m.uas_id, m), LOOKAHEAD_QOS
    )
    clock_pub = probe.create_publisher(Clock, "/clock", 10)
    try:
        with ProcessGroup(env=ros_env, log_dir=tmp_path / "logs") as group:
            group.start(spec)
            assert spin_until(executor, lambda: len(plans) == 3, 60.0), group.check()
            for uas, msg in plans.items():
                assert msg.uas_id == uas
                assert time_to_seconds(msg.t0) == pytest.approx(START_DELAY)  # sim time
            wanted = {
                (name, f"/uas_{uas}")
                for uas in IDS
                for name in ("planner", "trajectory_broadcast", "ca_mpc")
            }
            names: set = set()

            def discovered() -> bool:
                names.update(probe.get_node_names_and_namespaces())
                return wanted <= names

            assert spin_until(executor, discovered, 30.0), wanted - names
            # The clock moves: every CA-MPC, on the host's time source, broadcasts on it.
            tick = Clock()
            tick.clock.sec = 1

            def publish_and_check() -> bool:
                clock_pub.publish(tick)
                return len(lookaheads) == 3 and all(
                    time_to_seconds(m.t0) >= 1.0 for m in lookaheads.values()
                )

            assert spin_until(executor, publish_and_check, 30.0), lookaheads
            host = ("uas_host_1", "/l2f_hosts")
            assert host in names
            la_subs = probe.get_subscriptions_info_by_topic("/l2f/lookahead")
            ours = [s for s in la_subs if s.node_name != "uas_host_probe"]
            assert [(s.node_name, s.node_namespace) for s in ours] == [host]
            clock_subs = [
                s
                for s in probe.get_subscriptions_info_by_topic("/clock")
                if s.node_name != "uas_host_probe"
            ]
            assert len(clock_subs) <= 2, [(s.node_name, s.node_namespace) for s in clock_subs]
            assert group.check() == []
    finally:
        probe.destroy_node()
