"""The bag recorder's and the visualisation node's parameters (see :mod:`l2f_core.params`).

No rclpy here: the documentation reads the tables too.
"""

from __future__ import annotations

from l2f_core.params import Kind, ParamSpec, ParamTable

RECORDED_PREFIXES = ("/l2f", "/uas_", "/clock")
"""Topic name prefixes the bag recorder records by default."""

_PERIOD = dict(low=0.0, low_open=True)

BAG_RECORDER_PARAMETERS = ParamTable(
    "bag_recorder",
    "Records every matching topic into an MCAP bag (`bag_recorder`).",
    (
        ParamSpec("bag_path", Kind.STRING, "", "folder of the new bag (must not exist)"),
        ParamSpec("prefixes", Kind.STRING_ARRAY, list(RECORDED_PREFIXES),
                  "topic name prefixes recorded"),
        ParamSpec("discovery_period_s", Kind.FLOAT, 1.0,
                  "how often the graph is searched for new topics", "s, wall", **_PERIOD),
        ParamSpec("flush_period_s", Kind.FLOAT, 1.0,
                  "messages are put on disk this often (crash safety)", "s, wall", **_PERIOD),
        ParamSpec("drain_period_s", Kind.FLOAT, 0.02,
                  "record_for takes the waiting messages this often", "s, wall", **_PERIOD),
    ),
)  # fmt: skip
"""Every parameter of the bag recorder."""

VIZ_PARAMETERS = ParamTable(
    "viz",
    "Paths and markers of every UAS of a run for RViz 2 or Foxglove (`viz_node`).",
    (
        ParamSpec("uas_ids", Kind.INT_ARRAY, [1], "UAS ids to draw"),
        ParamSpec("frame_id", Kind.STRING, "map", "world frame (ENU)"),
        ParamSpec("rate_hz", Kind.FLOAT, 2.0, "marker and flown-path rate", "Hz", **_PERIOD),
        ParamSpec("mission_file", Kind.STRING, "",
                  "mission YAML whose regions are drawn ('': none)"),
    ),
)  # fmt: skip
"""Every parameter of the visualisation node."""
