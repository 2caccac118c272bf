"""Latched reports that a UAS node holds its mission plan (``/l2f/ready``).

The simulator holds the clock at t = 0 until every vehicle's nodes have reported
(``wait_plans_held``). Seeing a node's plan subscription on the graph is not enough: the
planner's writer may match that reader seconds later on a loaded machine, and a CA-MPC
node whose plan came 1.8 s into a case-study flight let its UAS fly unresolved into a
conflict (0.076 m against delta 0.1 m). Each report is an ``Event`` (``uas_id``, code
:data:`PLAN_HELD`, ``detail`` the node's name) on a TRANSIENT_LOCAL topic, so a simulator
that subscribes later still receives every node's report.
"""

from __future__ import annotations

from l2f_interfaces.msg import Event
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from l2f_core.ros.qos import LATCHED_QOS

READY_TOPIC = "/l2f/ready"
"""Shared topic of the reports (one latched sample per reporting node)."""

PLAN_HELD = "plan_held"
"""``Event.code`` of a node's report that it holds its plan."""

RECORDER_MATCHES_TOPIC = "/bag_recorder/matches"
"""The bag recorder's latched reports (``Event``, code :data:`RECORDING_MATCHED`). Outside
the recorded prefixes: a replayed bag is then recorded without the first recorder's."""

RECORDING_MATCHED = "recording_matched"
"""``Event.code`` of the bag recorder's report: ``detail`` is a JSON object, recorded topic
-> publishers its subscription is matched with. A recorder subscription that exists on
the graph need not be matched with every writer of a shared topic yet (a CI bag missed a
UAS' first 0.5 s of look-aheads that way), and only the reader knows its matches."""

READY_READER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1024,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""For a reader of the reports: each writer keeps its one report (``LATCHED_QOS``), but
a keyless topic is one instance, so a reader of depth 1 would keep only the newest of
the reports that arrive together."""


class PlanHeldReporter:
    """Publishes one report for ``node`` (of UAS ``uas_id``) at its first plan."""

    def __init__(self, node: Node, uas_id: int) -> None:
        self._node = node
        self._uas_id = int(uas_id)
        self._pub = node.create_publisher(Event, READY_TOPIC, LATCHED_QOS)
        self.reported = False

    def report(self) -> None:
        """Report once (later calls do nothing): the node holds a valid plan."""
        if self.reported:
            return
        msg = Event(uas_id=self._uas_id, level=Event.LEVEL_INFO, code=PLAN_HELD)
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.detail = self._node.get_fully_qualified_name()
        self._pub.publish(msg)
        self.reported = True
