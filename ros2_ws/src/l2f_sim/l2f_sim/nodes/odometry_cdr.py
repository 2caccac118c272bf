"""One vehicle's ``nav_msgs/Odometry`` written straight into its CDR bytes.

The simulator publishes every vehicle's odometry at 40 Hz. Building the rclpy message and
letting rclpy serialise it costs 1.78 ms per tick for 16 vehicles, about a fifth of the
simulator's CPU; the same bytes published as they are cost 0.07 ms. A
vehicle's message differs from tick to tick only in its stamp and its 13 state numbers,
so :class:`OdometryPacker` serialises one template with rclpy and patches those fields
in place (``Publisher.publish`` takes serialised bytes). Where each field lies is found
by serialising the template with marker values and looking for their bytes, not assumed
from the CDR alignment rules, so a layout the search cannot resolve raises at start-up
instead of publishing wrong bytes.
"""

from __future__ import annotations

import struct

import numpy as np
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message

_CDR_LE = b"\x00\x01"
"""Encapsulation of little-endian plain CDR, the first two bytes of the serialised form."""

_STATE = ("px", "py", "pz", "qx", "qy", "qz", "qw", "vx", "vy", "vz", "wx", "wy", "wz")
"""The patched doubles, in :meth:`OdometryPacker.pack`'s order."""


def _fields(msg: Odometry):
    """The message's attribute paths of :data:`_STATE` (object, attribute name)."""
    pose, twist = msg.pose.pose, msg.twist.twist
    return (
        (pose.position, "x"), (pose.position, "y"), (pose.position, "z"),
        (pose.orientation, "x"), (pose.orientation, "y"), (pose.orientation, "z"),
        (pose.orientation, "w"),
        (twist.linear, "x"), (twist.linear, "y"), (twist.linear, "z"),
        (twist.angular, "x"), (twist.angular, "y"), (twist.angular, "z"),
    )  # fmt: skip


class OdometryPacker:
    """Serialised ``nav_msgs/Odometry`` of one vehicle, with given frame ids.

    Parameters
    ----------
    frame_id, child_frame_id : str
        ``header.frame_id`` (the world frame) and ``child_frame_id`` (the body frame).
    """

    def __init__(self, frame_id: str, child_frame_id: str) -> None:
        msg = Odometry()
        msg.header.frame_id = frame_id
        msg.child_frame_id = child_frame_id
        # Markers: distinct values whose bytes cannot occur by chance elsewhere.
        msg.header.stamp.sec, msg.header.stamp.nanosec = 0x5EC0_1D01, 0x0A05_EC02
        for i, (obj, name) in enumerate(_fields(msg)):
            setattr(obj, name, float.fromhex(f"0x1.{i + 1:02x}5a5a5a5a5a5p-777"))
        marked = serialize_message(msg)
        if marked[:2] != _CDR_LE:
            raise ValueError(f"odometry is not little-endian CDR here (header {marked[:4]!r})")
        self._sec = self._offset(marked, struct.pack("<i", msg.header.stamp.sec), "sec")
        self._nanosec = self._offset(marked, struct.pack("<I", msg.header.stamp.nanosec), "ns")
        self._state = [
            self._offset(marked, struct.pack("<d", getattr(obj, name)), _STATE[i])
            for i, (obj, name) in enumerate(_fields(msg))
        ]
        # The template: the markers zeroed (the covariances and the rest stay as built).
        self._buf = bytearray(marked)
        struct.pack_into("<iI", self._buf, self._sec, 0, 0)
        for off in self._state:
            struct.pack_into("<d", self._buf, off, 0.0)
        if self._nanosec != self._sec + 4:
            raise ValueError("odometry stamp fields are not adjacent in the CDR layout")

    @staticmethod
    def _offset(data: bytes, needle: bytes, name: str) -> int:
        at = data.find(needle)
        if at < 0 or data.find(needle, at + 1) >= 0:
            raise ValueError(f"odometry field {name}: no unique place in the CDR layout")
        return at

    def pack(
        self,
        sec: int,
        nanosec: int,
        position: np.ndarray,
        orientation_xyzw: np.ndarray,
        linear: np.ndarray,
        angular: np.ndarray,
    ) -> bytes:
        """The serialised message.

        Stamp ``sec`` / ``nanosec``; position [m], orientation (x, y, z, w), body-frame
        linear [m/s] and angular [rad/s] velocity.
        """
        buf = self._buf
        struct.pack_into("<iI", buf, self._sec, int(sec), int(nanosec))
        values = np.concatenate([position, orientation_xyzw, linear, angular]).astype(float)
        for off, value in zip(self._state, values.tolist(), strict=True):
            struct.pack_into("<d", buf, off, value)
        return bytes(buf)
