"""Plan-follower node: flies one UAS' mission plan unmodified (no deconfliction).

Subscribes the latched ``plan`` (l2f_interfaces/MissionPlan, TRANSIENT_LOCAL) of its
namespace and publishes ``setpoint`` (l2f_interfaces/FullStateSetpoint, world frame) at
``rate_hz`` on the node clock (simulated time under ``use_sim_time``): the plan sampled at
that time (:class:`l2f_sim.trajectory.PlanTrajectory`), the first position before ``t0``,
the last one after the end. The first setpoint goes out as soon as the plan arrives, which
tells the simulator this stream is ready. This is what a UAS does when collision
avoidance (``ca_mpc_node``) is off.
"""

from __future__ import annotations

from l2f_interfaces.msg import FullStateSetpoint, MissionPlan
from rclpy.node import Node

from l2f_core.ros.node_main import run_node
from l2f_core.ros.parameters import ParameterBinding
from l2f_core.ros.qos import LATCHED_QOS, STATE_QOS
from l2f_core.ros.readiness import PlanHeldReporter
from l2f_deconflict.nodes.conversions import plan_arrays
from l2f_sim.nodes.plan_follower_parameters import PLAN_FOLLOWER_PARAMETERS
from l2f_sim.trajectory import PlanTrajectory


class PlanFollowerNode(Node):
    """Turns the latched plan into a setpoint stream (run in namespace ``/uas_<id>``)."""

    def __init__(self, context=None, parameter_overrides=None) -> None:
        super().__init__("plan_follower", context=context, parameter_overrides=parameter_overrides)
        self._param_binding = ParameterBinding(self, PLAN_FOLLOWER_PARAMETERS)
        values = self._param_binding.values
        self._uas_id = values["uas_id"]
        rate = values["rate_hz"]
        self._yaw = values["yaw"]
        self._frame = values["frame_id"]
        self._plan: PlanTrajectory | None = None
        self.sent = 0
        self._pub = self.create_publisher(FullStateSetpoint, "setpoint", STATE_QOS)
        self._plan_held = PlanHeldReporter(self, self._uas_id)
        self.create_subscription(MissionPlan, "plan", self._on_plan, LATCHED_QOS)
        self.create_timer(1.0 / rate, self._on_timer)

    def _on_plan(self, msg: MissionPlan) -> None:
        try:
            t0, dt, states = plan_arrays(msg)
            self._plan = PlanTrajectory(t0, dt, states[:, 0:3], states[:, 3:6])
        except ValueError as exc:
            self.get_logger().error(f"plan rejected: {exc}")
            return
        self._plan_held.report()
        self.get_logger().info(
            f"plan of uas {msg.uas_id}: {states.shape[0]} states from t0={t0:.3f} s, "
            f"rho {msg.rho:.3f} m"
        )
        self._on_timer()

    def _on_timer(self) -> None:
        self._yaw = self._param_binding.take_changes().get("yaw", self._yaw)  # ros2 param set
        if self._plan is None:
            return
        now = self.get_clock().now()
        p, v, a = self._plan.sample(now.nanoseconds * 1e-9)
        msg = FullStateSetpoint()
        msg.header.stamp = now.to_msg()
        msg.header.frame_id = self._frame
        msg.position.x, msg.position.y, msg.position.z = (float(c) for c in p)
        msg.velocity.x, msg.velocity.y, msg.velocity.z = (float(c) for c in v)
        msg.acceleration.x, msg.acceleration.y, msg.acceleration.z = (float(c) for c in a)
        msg.yaw = self._yaw
        self._pub.publish(msg)
        self.sent += 1


def main(args=None) -> None:
    """Run the node until shutdown."""
    run_node(PlanFollowerNode, args)


if __name__ == "__main__":
    main()
