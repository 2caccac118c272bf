"""The UAS host node's own parameters (see :mod:`l2f_core.params`). No rclpy here.

A process hosting several UAS (``uas_host --uas-ids``) runs one host node
(``/l2f_hosts/uas_host_<first id>``) besides the UAS' nodes, which keep their own tables.
"""

from __future__ import annotations

from l2f_core.params import Kind, ParamSpec, ParamTable

UAS_HOST_PARAMETERS = ParamTable(
    "uas_host",
    "The host node of a process that runs several UAS (`uas_host --uas-ids`, namespace "
    "`/l2f_hosts`).",
    (
        ParamSpec("lookahead_topic", Kind.STRING, "/l2f/lookahead",
                  "shared look-ahead topic, subscribed once for all hosted UAS"),
        ParamSpec(
            "lean_uas_nodes", Kind.BOOL, False,
            "build the hosted UAS nodes without parameter services and QoS event handlers: "
            "ros2 param then reaches the host node only, and each executor cycle waits on "
            "far fewer entities",
        ),
    ),
)  # fmt: skip
"""Every parameter of the UAS host node."""
