"""Named QoS profiles shared by the L2F nodes.

State streams are BEST_EFFORT (a late sample is worthless, a newer one follows in 100 ms);
the resolution exchange and events are RELIABLE, events also TRANSIENT_LOCAL; plans are
TRANSIENT_LOCAL (latched), so a node that starts late still receives the mission plan.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

STATE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT
)
"""High-rate state (odometry, setpoints): newest sample only."""

LOOKAHEAD_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=32, reliability=ReliabilityPolicy.BEST_EFFORT
)
"""Look-aheads of every UAS on one shared topic: deep enough to hold one of each peer."""

PROTOCOL_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.RELIABLE
)
"""Resolution exchange and events: every message matters."""

EVENTS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=50,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""Events (offered by every publisher of ``/l2f/events``): RELIABLE and kept for late
joiners, so a recorder that matches a node's writer after its first events (a CA-MPC
node's ``plan_received``, often) still records them. VOLATILE readers match too."""

LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""Mission plans: late joiners receive the last one."""
