"""The shipped parameter files name only parameters the nodes declare, and set them."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from rclpy.parameter import Parameter

pytestmark = pytest.mark.nodes

CONFIG = Path(__file__).resolve().parents[2] / "ros2_ws/src/l2f_deconflict/config"


def _node_params(path: Path, node: str) -> dict:
    return yaml.safe_load(path.read_text())[f"/**/{node}"]["ros__parameters"]


@pytest.mark.parametrize("name", ["onboard.yaml", "paper.yaml"])
def test_parameter_files_set_declared_parameters(name, rclpy_context):
    from l2f_deconflict.nodes.ca_mpc_node import CaMpcNode
    from l2f_deconflict.nodes.trajectory_broadcast_node import TrajectoryBroadcastNode

    for cls, node_name in (
        (CaMpcNode, "ca_mpc"),
        (TrajectoryBroadcastNode, "trajectory_broadcast"),
    ):
        values = _node_params(CONFIG / name, node_name)
        node = cls(
            context=rclpy_context,
            parameter_overrides=[Parameter(k, value=v) for k, v in values.items()],
        )
        try:
            for key, value in values.items():
                assert node.has_parameter(key), f"{name}: {node_name} declares no {key!r}"
                assert node.get_parameter(key).value == value, key
        finally:
            node.destroy_node()
    # The two files differ exactly in the improvements beside the paper.
    onboard = _node_params(CONFIG / "onboard.yaml", "ca_mpc")
    paper = _node_params(CONFIG / "paper.yaml", "ca_mpc")
    differ = {k for k in onboard if onboard[k] != paper[k]}
    assert differ == {
        "separation_margin",
        "tube_margin",
        "smooth_inputs",
        "segment_separation",
        "avoid_others",
        "candidate_search",
        "repeat_proposal",
        "follow_late_proposal",
        "high_acts_after_s",
    }
