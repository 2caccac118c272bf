"""Planner node: publishes one UAS' mission plan and its tube radius rho (latched).

The plan comes from a plan file (``./l2f plan MISSION.yaml --out PLAN.npz``, format in the
README); the row of this node's ``uas_id`` is published on ``plan`` with TRANSIENT_LOCAL
durability, so nodes that start later still receive it. Step 0 of the plan is flown at
``start_time_s`` (ROS time) when it is set, else at node start + ``start_delay_s``: a
wall-clock fleet whose planners start at different moments gives them all one
``start_time_s``, so the plans keep the timing they were planned with.
"""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Vector3
from l2f_interfaces.msg import MissionPlan
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from l2f_core.ros.hosting import HostableNode
from l2f_core.ros.node_main import run_node
from l2f_core.ros.parameters import ParameterBinding
from l2f_planner.nodes.planner_parameters import PLANNER_PARAMETERS

PLAN_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
"""Latched, as every subscriber of ``plan`` expects."""


def load_plan_row(path: str, uas_id: int) -> dict:
    """The plan of ``uas_id`` from a plan file: dt, positions, velocities, rho, plan time."""
    with np.load(path, allow_pickle=False) as data:
        missing = [k for k in ("dt", "uas_ids", "positions", "velocities", "rho") if k not in data]
        if missing:
            raise ValueError(f"plan file {path} lacks key(s) {missing}")
        ids = [int(i) for i in data["uas_ids"]]
        if uas_id not in ids:
            raise ValueError(f"plan file {path} has no uas_id {uas_id} (has {ids})")
        row = ids.index(uas_id)
        times = data["plan_time_s"] if "plan_time_s" in data else np.zeros(len(ids))
        plan = {
            "dt": float(data["dt"]),
            "positions": np.asarray(data["positions"][row], dtype=float),
            "velocities": np.asarray(data["velocities"][row], dtype=float),
            "rho": float(data["rho"][row]),
            "plan_time_s": float(times[row]),
        }
    for key in ("positions", "velocities"):
        if plan[key].ndim != 2 or plan[key].shape[1] != 3 or not np.all(np.isfinite(plan[key])):
            raise ValueError(f"plan file {path}: {key}[{row}] must be finite (K, 3)")
    k = plan["positions"].shape[0]
    if k < 2 or plan["velocities"].shape[0] != k:
        raise ValueError(
            f"plan file {path}: uas {uas_id} needs >= 2 states with as many velocities, got "
            f"{k} positions and {plan['velocities'].shape[0]} velocities"
        )
    if not (np.isfinite(plan["dt"]) and plan["dt"] > 0.0):
        raise ValueError(f"plan file {path}: dt must be finite and > 0, got {plan['dt']}")
    if not np.isfinite(plan["rho"]):
        raise ValueError(f"plan file {path}: rho[{row}] must be finite, got {plan['rho']}")
    return plan


class PlannerNode(HostableNode):
    """Publishes ``plan`` (l2f_interfaces/MissionPlan) for one UAS."""

    def __init__(self, **node_options) -> None:
        super().__init__("planner", **node_options)
        values = ParameterBinding(self, PLANNER_PARAMETERS).values
        self._uas_id = values["uas_id"]
        plan_file = values["plan_file"]
        delay = values["start_delay_s"]
        start = values["start_time_s"]
        frame = values["frame_id"]
        if not plan_file:
            raise ValueError("parameter plan_file is empty: give the plan .npz to publish")
        plan = load_plan_row(plan_file, self._uas_id)
        if start > 0.0:
            t0 = round(start * 1e9)
        else:
            t0 = self.get_clock().now().nanoseconds + round(delay * 1e9)
        msg = MissionPlan()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = frame
        msg.uas_id = self._uas_id
        msg.t0 = Time(sec=t0 // 1_000_000_000, nanosec=t0 % 1_000_000_000)
        msg.dt = plan["dt"]
        msg.rho = plan["rho"]
        msg.satisfied = plan["rho"] > 0.0
        msg.plan_time_s = plan["plan_time_s"]
        msg.planner_status = "from_file"
        msg.positions = [Point(x=a, y=b, z=c) for a, b, c in plan["positions"].tolist()]
        msg.velocities = [Vector3(x=a, y=b, z=c) for a, b, c in plan["velocities"].tolist()]
        self._pub = self.create_publisher(MissionPlan, "plan", PLAN_QOS)
        self._pub.publish(msg)
        if self.get_parameter("use_sim_time").value:
            # t0 is fixed and the plan latched: the node needs no /clock from now on (its
            # 40 Hz wake-ups cost this idle node about 4 % of a core).
            self.set_parameters([Parameter("use_sim_time", value=False)])
        self.get_logger().info(
            f"published plan of uas {self._uas_id}: {len(msg.positions)} states, "
            f"rho {msg.rho:.3f} m"
        )


def main(args=None) -> None:
    """Run the node until shutdown."""
    run_node(PlannerNode, args)


if __name__ == "__main__":
    main()
