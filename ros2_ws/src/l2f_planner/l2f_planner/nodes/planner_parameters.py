"""The planner node's parameters, defined once (see :mod:`l2f_core.params`).

No rclpy here: the documentation reads the table too.
"""

from __future__ import annotations

from l2f_core.params import Kind, ParamSpec, ParamTable

PLANNER_PARAMETERS = ParamTable(
    "planner",
    "Publishes one UAS' plan from a plan file, latched (`planner_node`, namespace "
    "`/uas_<id>`).",
    (
        ParamSpec("uas_id", Kind.INT, 1, "this vehicle's id", low=0, low_open=True),
        ParamSpec("plan_file", Kind.STRING, "", "plan file (.npz) holding this vehicle's plan"),
        ParamSpec("start_delay_s", Kind.FLOAT, 2.0, "step 0 this long after the node's start",
                  "s", low=0.0, finite=True),
        ParamSpec("start_time_s", Kind.FLOAT, 0.0,
                  "ROS time of step 0 (0: the node's start + start_delay_s)", "s", low=0.0,
                  finite=True),
        ParamSpec("frame_id", Kind.STRING, "map", "world frame"),
    ),
)  # fmt: skip
"""Every parameter of the planner node."""
