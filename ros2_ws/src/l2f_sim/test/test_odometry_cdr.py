"""The packed odometry bytes decode to the message rclpy would have sent."""

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message

from l2f_sim.nodes.odometry_cdr import OdometryPacker


def _built(frame, child, sec, nanosec, p, q, v, w) -> Odometry:
    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    msg.header.frame_id, msg.child_frame_id = frame, child
    pose, twist = msg.pose.pose, msg.twist.twist
    pose.position.x, pose.position.y, pose.position.z = (float(c) for c in p)
    o = pose.orientation
    o.x, o.y, o.z, o.w = (float(c) for c in q)
    twist.linear.x, twist.linear.y, twist.linear.z = (float(c) for c in v)
    twist.angular.x, twist.angular.y, twist.angular.z = (float(c) for c in w)
    return msg


@pytest.mark.parametrize("child", ["uas_1/base_link", "uas_12/base_link", "b"])
def test_packed_bytes_decode_to_the_built_message(child):
    rng = np.random.default_rng(5)
    packer = OdometryPacker("map", child)
    for _ in range(50):
        sec, nanosec = int(rng.integers(0, 2**31)), int(rng.integers(0, 10**9))
        p, q, v, w = rng.normal(size=3), rng.normal(size=4), rng.normal(size=3), rng.normal(size=3)
        packed = packer.pack(sec, nanosec, p, q, v, w)
        built = _built("map", child, sec, nanosec, p, q, v, w)
        # Equal but for CDR padding, which rclpy leaves uninitialised.
        assert len(packed) == len(serialize_message(built))
        assert deserialize_message(packed, Odometry) == built
    back = deserialize_message(packed, Odometry)
    assert back.child_frame_id == child and back.header.stamp.nanosec == nanosec
    assert back.twist.twist.angular.z == w[2]


def test_a_message_packed_once_is_not_changed_by_the_next():
    packer = OdometryPacker("map", "uas_1/base_link")
    first = packer.pack(1, 2, np.ones(3), np.ones(4), np.ones(3), np.ones(3))
    packer.pack(3, 4, np.zeros(3), np.zeros(4), np.zeros(3), np.zeros(3))
    assert deserialize_message(first, Odometry).pose.pose.position.x == 1.0
