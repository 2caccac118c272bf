"""Visualisation node: paths and markers of a run for RViz / Foxglove (root namespace).

Publishes, for every UAS id of ``uas_ids``:

* ``/uas_<id>/path/planned`` (``nav_msgs/Path``, latched): the mission plan;
* ``/uas_<id>/path/flown`` (``nav_msgs/Path``): the odometry so far, one pose per 2 cm;

and ``/l2f/markers`` (``visualization_msgs/MarkerArray``, at ``rate_hz``): each plan's
robustness tube (cubes of side 2 rho), the mission's regions (``mission_file``, optional)
and, for a second after each ``conflict_detected`` event, a sphere at both UAS of the pair.
Everything is drawn in ``frame_id`` (``map``, ENU). The bag recorder records these topics
with the rest, so a replayed bag shows the same picture.
"""

from __future__ import annotations

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, PoseStamped
from l2f_interfaces.msg import Event, MissionPlan
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from l2f_core.ros.node_main import run_node
from l2f_core.ros.parameters import ParameterBinding
from l2f_core.ros.polling import PolledGroup, take_all
from l2f_core.ros.qos import LATCHED_QOS, PROTOCOL_QOS, STATE_QOS
from l2f_deconflict.nodes.conversions import plan_arrays
from l2f_sim.nodes.recorder_parameters import VIZ_PARAMETERS
from l2f_sim.visual import (
    REGION_COLOURS,
    FlownTrack,
    mission_regions,
    tube_centres,
    uas_colour,
)

MARKERS_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
)
ODOM_BACKLOG_QOS = QoSProfile(
    depth=64, reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE
)
"""The odometry this node reads: the samples of up to 64 odometry periods, which it takes
at each draw (20 of them at 40 Hz odometry and 2 Hz draws)."""


def _colour(rgba) -> ColorRGBA:
    return ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def _point(p) -> Point:
    return Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))


class VizNode(Node):
    """Paths and markers of every UAS of the run."""

    def __init__(self, **node_options) -> None:
        super().__init__("viz", **node_options)

        values = ParameterBinding(self, VIZ_PARAMETERS).values
        ids = values["uas_ids"]
        self._frame = values["frame_id"]
        rate = values["rate_hz"]
        mission_file = values["mission_file"]
        self._regions = []
        if mission_file:
            from l2f_planner.mission import load_mission

            self._regions = mission_regions(load_mission(mission_file))
        self._plans: dict[int, MissionPlan] = {}
        self._tracks = {u: FlownTrack() for u in ids}
        self._last_odom: dict[int, Point] = {}
        self._conflicts: list[tuple[float, int, int]] = []
        self._planned_pub = {
            u: self.create_publisher(Path, f"/uas_{u}/path/planned", LATCHED_QOS) for u in ids
        }
        self._flown_pub = {
            u: self.create_publisher(Path, f"/uas_{u}/path/flown", STATE_QOS) for u in ids
        }
        self._markers = self.create_publisher(MarkerArray, "/l2f/markers", MARKERS_QOS)
        # Polled: taken at each draw, not one executor wake-up per sample (40 Hz per UAS
        # would cost this node 0.16 of a core in the 4-UAS demo).
        polled = PolledGroup()
        self._odom_subs = {}
        for u in ids:
            self.create_subscription(
                MissionPlan, f"/uas_{u}/plan", lambda m, u=u: self._on_plan(u, m), LATCHED_QOS
            )
            self._odom_subs[u] = self.create_subscription(
                Odometry,
                f"/uas_{u}/odom",
                lambda m, u=u: self._on_odom(u, m),
                ODOM_BACKLOG_QOS,
                callback_group=polled,
            )
        self.create_subscription(Event, "/l2f/events", self._on_event, PROTOCOL_QOS)
        self.create_timer(1.0 / rate, self._publish)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_plan(self, uas: int, msg: MissionPlan) -> None:
        try:
            plan_arrays(msg)  # a plan no node flies is not drawn either
        except ValueError as exc:
            self.get_logger().warning(f"plan of uas {uas} rejected: {exc}")
            return
        self._plans[uas] = msg
        path = Path()
        path.header.frame_id = self._frame
        path.header.stamp = msg.t0
        for p in msg.positions:
            pose = PoseStamped()
            pose.header.frame_id = self._frame
            pose.pose.position = p
            pose.pose.orientation.w = 1.0
            path.poses.append(pose)
        self._planned_pub[uas].publish(path)

    def _on_odom(self, uas: int, msg: Odometry) -> None:
        p = msg.pose.pose.position
        self._last_odom[uas] = p
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self._tracks[uas].add(stamp, (p.x, p.y, p.z))

    def _on_event(self, msg: Event) -> None:
        if msg.code == "conflict_detected":
            self._conflicts.append((self._now(), int(msg.uas_id), int(msg.peer_id)))

    def _publish(self) -> None:
        for uas, sub in self._odom_subs.items():
            for msg, _ in take_all(sub):
                self._on_odom(uas, msg)
        stamp = self.get_clock().now().to_msg()
        for uas, track in self._tracks.items():
            path = Path()
            path.header.frame_id = self._frame
            path.header.stamp = stamp
            for _, q in track.points:
                pose = PoseStamped()
                pose.header.frame_id = self._frame
                pose.pose.position = _point(q)
                pose.pose.orientation.w = 1.0
                path.poses.append(pose)
            self._flown_pub[uas].publish(path)
        out = MarkerArray()
        for uas, plan in sorted(self._plans.items()):
            m = self._marker("tubes", uas, Marker.CUBE_LIST, stamp)
            side = 2.0 * max(float(plan.rho), 0.0)
            m.scale.x = m.scale.y = m.scale.z = side if side > 0 else 0.001
            m.color = _colour(uas_colour(uas, 0.12))
            pts = [(p.x, p.y, p.z) for p in plan.positions]
            m.points = [_point(c) for c in tube_centres(pts, float(plan.rho))] if pts else []
            out.markers.append(m)
        for i, r in enumerate(self._regions):
            m = self._marker("regions", i, Marker.CUBE, stamp)
            m.pose.position = _point(r.centre)
            m.pose.orientation.w = 1.0
            m.scale.x, m.scale.y, m.scale.z = r.size
            m.color = _colour(REGION_COLOURS.get(r.kind, REGION_COLOURS["region"]))
            m.text = r.name
            out.markers.append(m)
        now = self._now()
        self._conflicts = [c for c in self._conflicts if now - c[0] < 1.0]
        m = self._marker("conflicts", 0, Marker.SPHERE_LIST, stamp)
        m.scale.x = m.scale.y = m.scale.z = 0.15
        m.color = _colour((1.0, 0.0, 0.0, 0.6))
        m.lifetime = Duration(sec=1)
        for _, a, b in self._conflicts:
            m.points += [self._last_odom[u] for u in (a, b) if u in self._last_odom]
        out.markers.append(m)
        self._markers.publish(out)

    def _marker(self, ns: str, mid: int, kind: int, stamp) -> Marker:
        m = Marker()
        m.header.frame_id = self._frame
        m.header.stamp = stamp
        m.ns = ns
        m.id = int(mid)
        m.type = kind
        m.action = Marker.ADD
        m.pose.orientation.w = 1.0
        return m


def main(args=None) -> None:
    """Run the node until shutdown."""
    run_node(VizNode, args)


if __name__ == "__main__":
    main()
