"""The RViz configuration a run writes subscribes to what the visualisation node publishes."""

from __future__ import annotations

import pytest
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from l2f_sim.nodes.viz_node import VizNode
from l2f_sim.rviz_config import rviz_config

pytestmark = pytest.mark.nodes


def test_every_display_gets_what_the_viz_node_publishes(rclpy_context):
    ids = [1, 2, 5]
    node = VizNode(context=rclpy_context, parameter_overrides=[Parameter("uas_ids", value=ids)])
    try:
        displays = rviz_config(ids)["Visualization Manager"]["Displays"]
        topics = {d["Topic"]["Value"]: d["Topic"] for d in displays if "Topic" in d}
        published = {
            name
            for name, _ in node.get_publisher_names_and_types_by_node(node.get_name(), "/")
            if name.startswith(("/uas_", "/l2f/markers"))
        }
        # Every path and the markers are shown, nothing the node does not publish.
        assert set(topics) == published, (sorted(topics), sorted(published))
        for name, sub in topics.items():
            (pub,) = node.get_publishers_info_by_topic(name)
            qos = pub.qos_profile
            # A reliable subscription needs a reliable writer; transient-local, a latched one.
            if sub["Reliability Policy"] == "Reliable":
                assert qos.reliability == ReliabilityPolicy.RELIABLE, name
            if sub["Durability Policy"] == "Transient Local":
                assert qos.durability == DurabilityPolicy.TRANSIENT_LOCAL, name
            # The latched plan is asked for as latched: a volatile display would miss it.
            if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL:
                assert sub["Durability Policy"] == "Transient Local", name
    finally:
        node.destroy_node()
