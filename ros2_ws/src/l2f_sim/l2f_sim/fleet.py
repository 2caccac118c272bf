"""Which node processes a fleet runs: one description used by ./l2f and by ros2 launch.

:func:`fleet_node_specs` lists, for a plan file and its UAS, the shared conflict-resolution
service and per UAS (namespace ``/uas_<id>``) a planner node and a trajectory-broadcast
node. :mod:`l2f_sim.launcher` starts these specs as processes here; ``launch/fleet.launch.py``
turns the same specs into ``launch_ros`` actions on a native install.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from l2f_sim.launcher import NodeSpec


@dataclass(frozen=True)
class FleetConfig:
    """Settings shared by the fleet's nodes.

    Attributes
    ----------
    policy : str
        Conflict-resolution policy of the service (``greedy``, ``random``, ``milp``, ...).
    delta : float
        Minimum separation [m], inf-norm.
    start_delay_s : float
        Step 0 of every plan is flown this long after its planner node starts [s].
    horizon_steps : int
        Look-ahead length N.
    """

    policy: str = "greedy"
    delta: float = 0.1
    start_delay_s: float = 3.0
    horizon_steps: int = 40

    def __post_init__(self) -> None:
        if not self.delta > 0.0:
            raise ValueError(f"delta must be > 0, got {self.delta!r}")
        if self.horizon_steps < 1:
            raise ValueError(f"horizon_steps must be >= 1, got {self.horizon_steps!r}")
        if self.start_delay_s < 0.0:
            raise ValueError(f"start_delay_s must be >= 0, got {self.start_delay_s!r}")


def uas_namespace(uas_id: int) -> str:
    """Namespace of a UAS' nodes."""
    return f"/uas_{int(uas_id)}"


def fleet_node_specs(
    plan_file: str, uas_ids: Sequence[int], config: FleetConfig = FleetConfig()
) -> list[NodeSpec]:
    """Node processes of a fleet flying the plans of ``plan_file``."""
    ids = [int(i) for i in uas_ids]
    if not ids or len(set(ids)) != len(ids) or min(ids) <= 0:
        raise ValueError(f"uas_ids must be distinct positive ids, got {list(uas_ids)}")
    specs = [
        NodeSpec("l2f_deconflict", "conflict_resolution_server", "/l2f", {"policy": config.policy})
    ]
    for uas in ids:
        ns = uas_namespace(uas)
        specs.append(
            NodeSpec(
                "l2f_planner",
                "planner_node",
                ns,
                {"uas_id": uas, "plan_file": plan_file, "start_delay_s": config.start_delay_s},
            )
        )
        specs.append(
            NodeSpec(
                "l2f_deconflict",
                "trajectory_broadcast_node",
                ns,
                {"uas_id": uas, "delta": config.delta, "horizon_steps": config.horizon_steps},
            )
        )
    return specs
