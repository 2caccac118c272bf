"""A bag whose recorder died without closing it is recovered up to its last flush."""

import shutil

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from l2f_sim.bag import BagWriter, l2f_typestore, read_bag, recover_bag


def _odom(store, x: float) -> bytes:
    header = store.types["std_msgs/msg/Header"](
        stamp=store.types["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id="map"
    )
    pose = store.types["geometry_msgs/msg/PoseWithCovariance"](
        pose=store.types["geometry_msgs/msg/Pose"](
            position=store.types["geometry_msgs/msg/Point"](x=x, y=0.0, z=1.0),
            orientation=store.types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        ),
        covariance=np.zeros(36),
    )
    twist = store.types["geometry_msgs/msg/TwistWithCovariance"](
        twist=store.types["geometry_msgs/msg/Twist"](
            linear=store.types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
            angular=store.types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
        ),
        covariance=np.zeros(36),
    )
    odom = store.types["nav_msgs/msg/Odometry"](
        header=header, child_frame_id="base_link", pose=pose, twist=twist
    )
    return bytes(store.serialize_cdr(odom, "nav_msgs/msg/Odometry"))


def test_recover_keeps_every_flushed_message_and_drops_the_cut_tail(tmp_path):
    store = l2f_typestore()
    bag = tmp_path / "bag"
    writer = BagWriter(bag, store)
    writer.add_topic("/uas_1/odom", "nav_msgs/msg/Odometry")
    for k in range(30):
        writer.write("/uas_1/odom", 1_000 + k, _odom(store, 0.1 * k))
    writer.flush()
    for k in range(30, 40):  # still in memory when the recorder "dies"
        writer.write("/uas_1/odom", 1_000 + k, _odom(store, 0.1 * k))
    crashed = tmp_path / "crashed"
    shutil.copytree(bag, crashed)  # what the disk holds at the crash: no metadata.yaml
    writer.close()
    with (crashed / "bag.mcap").open("ab") as f:
        f.write(b"\x06\xff\xff\x00\x00\x00\x00\x00\x00partial")  # a record cut short
    with pytest.raises(Exception):  # noqa: B017 -- rosbags' own error types
        Reader(crashed).open()
    counts = recover_bag(crashed, tmp_path / "recovered", store)
    assert counts == {"/uas_1/odom": 30}
    got = [m.msg.pose.pose.position.x for m in read_bag(tmp_path / "recovered", store)]
    np.testing.assert_allclose(got, 0.1 * np.arange(30))
    with pytest.raises(ValueError, match="no .mcap"):
        recover_bag(tmp_path / "nothing", tmp_path / "out2", store)
