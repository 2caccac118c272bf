"""The plan follower's parameters, defined once (see :mod:`l2f_core.params`). No rclpy here."""

from __future__ import annotations

from l2f_core.params import Kind, ParamSpec, ParamTable

PLAN_FOLLOWER_PARAMETERS = ParamTable(
    "plan_follower",
    "Flies one UAS' plan unmodified: its setpoint stream without deconfliction "
    "(`plan_follower_node`, namespace `/uas_<id>`).",
    (
        ParamSpec("uas_id", Kind.INT, 1, "this vehicle's id", low=0, low_open=True),
        ParamSpec("rate_hz", Kind.FLOAT, 10.0, "setpoint rate", "Hz", low=0.0, low_open=True),
        ParamSpec("yaw", Kind.FLOAT, 0.0, "yaw setpoint", "rad", finite=True, dynamic=True),
        ParamSpec("frame_id", Kind.STRING, "map", "world frame (ENU)"),
    ),
)
"""Every parameter of the plan follower."""
