"""The trajectory-broadcast node's parameters, defined once (see :mod:`l2f_core.params`).

No rclpy here: the documentation and the simulator's command line read the table too.
"""

from __future__ import annotations

from l2f_core.params import Kind, ParamSpec, ParamTable

INT, FLOAT, STR = Kind.INT, Kind.FLOAT, Kind.STRING

BROADCAST_PARAMETERS = ParamTable(
    "trajectory_broadcast",
    "Publishes one UAS' look-ahead and, without a CA-MPC node, checks its peers for "
    "conflicts (`trajectory_broadcast_node`, namespace `/uas_<id>`).",
    (
        ParamSpec("uas_id", INT, 1, "this vehicle's id", low=0, low_open=True),
        ParamSpec("priority", INT, 1, "Algorithm 1 priority", default_from="uas_id"),
        ParamSpec("horizon_steps", INT, 40, "look-ahead steps N", low=1),
        ParamSpec("rate_hz", FLOAT, 10.0, "broadcast rate", "Hz", low=0.0, low_open=True,
                  finite=True),
        ParamSpec("validity_s", FLOAT, 0.5, "look-ahead validity", "s", low=0.0, low_open=True,
                  finite=True),
        ParamSpec("delta", FLOAT, 0.1, "minimum separation, inf-norm", "m", low=0.0,
                  low_open=True, finite=True),
        ParamSpec("comm_range", FLOAT, 10.0, "communication range (inf: every peer)",
                  "m, inf-norm", low=0.0, low_open=True),
        ParamSpec("frame_id", STR, "map", "world frame"),
        ParamSpec("lookahead_topic", STR, "/l2f/lookahead", "shared look-ahead topic"),
        ParamSpec("events_topic", STR, "/l2f/events", "events topic"),
        ParamSpec("resolve_service", STR, "/l2f/resolve_conflict",
                  "conflict-resolution service"),
        ParamSpec("intended_timeout_s", FLOAT, 0.5,
                  "relay the CA-MPC node's look-ahead while it is at most this old", "s",
                  low=0.0, finite=True),
    ),
)  # fmt: skip
"""Every parameter of the trajectory-broadcast node."""
