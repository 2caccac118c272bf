"""rosbag2 directories (MCAP storage + metadata.yaml) written and read without ros2cli.

The layout is the one ``ros2 bag info/play`` reads on a native install; here the
``rosbags`` library writes it. Messages arrive already CDR-serialised (an rclpy subscription
with ``raw=True``), so recording copies bytes and never deserialises. The project's own
message definitions are registered from the ``.msg`` files l2f_interfaces installs
(:func:`l2f_typestore`, for writing); a bag is read with the definitions it was recorded
with (:func:`bag_typestore`), so one recorded by an older version still decodes.

Crashes. The MCAP writer keeps up to 1 MiB of messages in memory and writes the summary
and metadata.yaml when closed. :meth:`BagWriter.flush` (the recorder calls it every
second) puts everything received so far on disk as complete chunks; a bag whose recorder
died without closing is turned back into a readable one by :func:`recover_bag`
(``./l2f bag recover BAG``), which scans the chunks, as ``ros2 bag reindex`` would.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from rosbags.interfaces import (
    MessageDefinitionFormat,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

L2F_INTERFACES = "l2f_interfaces"


def qos_record(reliable: bool, transient_local: bool, depth: int = 1) -> Qos:
    """A rosbag2 ``offered_qos_profiles`` entry (KEEP_LAST ``depth``, default durations)."""
    zero = QosTime(sec=0, nsec=0)
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=max(1, int(depth)),
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        deadline=zero,
        lifespan=zero,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=zero,
        avoid_ros_namespace_conventions=False,
    )


def l2f_typestore(interfaces_share: Path | str | None = None):
    """Jazzy's standard types plus every ``l2f_interfaces/msg/*.msg`` definition.

    Parameters
    ----------
    interfaces_share : path, optional
        ``share/l2f_interfaces`` of the built workspace; found through the ament index
        when omitted.
    """
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(_installed_types(interfaces_share))
    return store


def _installed_types(interfaces_share: Path | str | None) -> dict:
    """The type definitions of the installed ``l2f_interfaces/msg/*.msg``."""
    if interfaces_share is None:
        from ament_index_python.packages import get_package_share_directory

        interfaces_share = get_package_share_directory(L2F_INTERFACES)
    types = {}
    for msg_file in sorted(Path(interfaces_share, "msg").glob("*.msg")):
        types.update(
            get_types_from_msg(msg_file.read_text(), f"{L2F_INTERFACES}/msg/{msg_file.stem}")
        )
    if not types:
        raise ValueError(f"no .msg files under {interfaces_share}/msg")
    return types


def bag_typestore(path: Path | str, interfaces_share: Path | str | None = None):
    """Jazzy's standard types plus the message definitions a bag was recorded with.

    rosbag2 keeps the definition of each topic's type (``.msg`` text, the MCAP schema).
    Decoded with those, a bag whose messages are an older form of the project's (a
    ``LookAhead`` with float64 arrays, for instance) still reads. Types that the bag
    holds no ``.msg`` definition of come from the installed ``l2f_interfaces``
    (:func:`l2f_typestore`; ``interfaces_share`` as there).
    """
    definitions: dict[str, str | None] = {}
    with Reader(Path(path)) as reader:
        for conn in reader.connections:
            d = conn.msgdef
            usable = d is not None and d.format is MessageDefinitionFormat.MSG and d.data.strip()
            definitions[conn.msgtype] = d.data if usable else None
    return _recorded_typestore(definitions, path, interfaces_share)


def changed_definitions(path: Path | str, interfaces_share: Path | str | None = None):
    """Message types ``path`` holds whose recorded definition differs from the installed one.

    Their bytes replayed over DDS (:class:`l2f_sim.nodes.bag_player.BagPlayer`, as
    ``ros2 bag play``) reach subscribers built on the installed definition, which cannot
    decode them.
    """
    installed = l2f_typestore(interfaces_share).fielddefs
    changed = set()
    with Reader(Path(path)) as reader:
        for conn in reader.connections:
            d = conn.msgdef
            if d is None or d.format is not MessageDefinitionFormat.MSG or not d.data.strip():
                continue  # read with the installed definition anyway
            # The type and every type it holds, as the bag recorded them.
            for name, fields in get_types_from_msg(d.data, conn.msgtype).items():
                if name in installed and installed[name] != fields:
                    changed.add(conn.msgtype)
    return sorted(changed)


def _recorded_typestore(definitions: dict, source, interfaces_share=None):
    """A typestore of Jazzy's types and ``definitions`` (type -> ``.msg`` text or None).

    A type without a definition that Jazzy lacks takes the installed one.
    """
    store = get_typestore(Stores.ROS2_JAZZY)
    recorded: dict = {}
    undefined = False
    for msgtype, text in definitions.items():
        if text is None:
            undefined = undefined or msgtype not in store.types
            continue
        try:
            recorded.update(get_types_from_msg(text, msgtype))
        except Exception as exc:  # rosbags raises its own parse errors
            raise ValueError(
                f"{source}: the recorded definition of {msgtype} does not parse: {exc}"
            ) from exc
    if undefined:
        recorded = {**_installed_types(interfaces_share), **recorded}
    store.register(recorded)
    return store


class BagWriter:
    """Append raw CDR messages to a new rosbag2 directory (MCAP)."""

    def __init__(self, path: Path | str, typestore) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise ValueError(f"bag path {self.path} already exists")
        self._store = typestore
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections: dict[str, object] = {}
        self.counts: dict[str, int] = {}

    def add_topic(self, topic: str, msgtype: str, offered_qos=()) -> None:
        """Declare ``topic`` of ``msgtype`` (e.g. ``nav_msgs/msg/Odometry``).

        ``offered_qos``: the publishers' QoS (:func:`qos_record` values), written into
        metadata.yaml as rosbag2 does, so that a player can offer the same (latched plans).
        """
        if topic in self._connections:
            return
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self._store, offered_qos_profiles=list(offered_qos)
        )
        self.counts[topic] = 0

    def write(self, topic: str, stamp_ns: int, data: bytes) -> None:
        """Write one serialised message received at ``stamp_ns`` [ns]."""
        self._writer.write(self._connections[topic], int(stamp_ns), bytes(data))
        self.counts[topic] += 1

    def flush(self) -> None:
        """Write the messages received so far to disk as a complete MCAP chunk."""
        storage = getattr(self._writer, "storage", None) if self._writer is not None else None
        # rosbags' MCAP writer (pinned version) keeps a pending chunk in memory.
        if storage is not None and getattr(storage, "chunk", None) is not None:
            if storage.chunk.bio.tell():
                storage.close_chunk()
            storage.bio.flush()

    def close(self) -> None:
        """Finish the file and write metadata.yaml."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass(frozen=True)
class BagMessage:
    """One message read back: topic, type, receive time [ns] and the decoded message."""

    topic: str
    msgtype: str
    stamp_ns: int
    msg: object


def read_bag(path: Path | str, typestore, topics: list[str] | None = None) -> Iterator[BagMessage]:
    """Messages of a rosbag2 directory in time order, decoded with ``typestore``."""
    with Reader(Path(path)) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        if not conns:  # rosbags reads every connection when given none
            return
        for conn, stamp, raw in reader.messages(connections=conns):
            yield BagMessage(
                conn.topic, conn.msgtype, stamp, typestore.deserialize_cdr(raw, conn.msgtype)
            )


@dataclass(frozen=True)
class RawMessage:
    """One message as stored: topic, type, receive time [ns] and its CDR bytes."""

    topic: str
    msgtype: str
    stamp_ns: int
    data: bytes


def bag_topics(path: Path | str) -> dict[str, str]:
    """Topic -> message type of every connection of a rosbag2 directory."""
    with Reader(Path(path)) as reader:
        return {c.topic: c.msgtype for c in reader.connections}


def bag_offered_qos(path: Path | str) -> dict[str, list]:
    """Topic -> the offered QoS profiles recorded in metadata.yaml (may be empty)."""
    with Reader(Path(path)) as reader:
        return {
            c.topic: list(getattr(c.ext, "offered_qos_profiles", []) or [])
            for c in reader.connections
        }


def read_bag_raw(path: Path | str, topics: list[str] | None = None) -> Iterator[RawMessage]:
    """Messages of a rosbag2 directory in time order, still CDR-serialised (for replay)."""
    with Reader(Path(path)) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        if not conns:
            return
        for conn, stamp, raw in reader.messages(connections=conns):
            yield RawMessage(conn.topic, conn.msgtype, stamp, bytes(raw))


# ------------------------------------------------------------------------------ recovery


def _mcap_records(buf: memoryview, start: int = 0) -> Iterator[tuple[int, memoryview]]:
    """(opcode, body) of the complete MCAP records of ``buf`` from ``start``."""
    pos = start
    while pos + 9 <= len(buf):
        op = buf[pos]
        (length,) = struct.unpack_from("<Q", buf, pos + 1)
        end = pos + 9 + length
        if end > len(buf):
            return  # a record cut short by the crash
        yield op, buf[pos + 9 : end]
        pos = end


def _string(body: memoryview, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", body, pos)
    return bytes(body[pos + 4 : pos + 4 + n]).decode(), pos + 4 + n


def recover_bag(src: Path | str, dst: Path | str, typestore=None) -> dict[str, int]:
    """Rewrite the complete chunks of a bag left unclosed by a crash as a new bag ``dst``.

    Only uncompressed chunks (what :class:`BagWriter` writes) are read; messages of a
    chunk cut short are lost. Returns the messages recovered per topic. ``typestore``:
    default, the definitions recorded in the chunks (:func:`bag_typestore`'s rule), so
    the new bag describes its messages as the old one did.
    """
    src, dst = Path(src), Path(dst)
    files = sorted(src.glob("*.mcap"))
    if not files:
        raise ValueError(f"{src}: no .mcap file to recover")
    schemas: dict[int, str] = {}
    definitions: dict[str, str | None] = {}
    channels: dict[int, tuple[str, str]] = {}
    messages: list[tuple[int, int, bytes]] = []
    for f in files:
        data = memoryview(f.read_bytes())
        if bytes(data[:8]) != b"\x89MCAP0\r\n":
            raise ValueError(f"{f}: not an MCAP file")
        for op, body in _mcap_records(data, 8):
            if op != 0x06:  # chunks hold everything BagWriter writes
                continue
            pos = 28
            compression, pos = _string(body, pos)
            if compression:
                raise ValueError(f"{f}: compressed chunk ({compression}) not supported")
            (size,) = struct.unpack_from("<Q", body, pos)
            for rop, rec in _mcap_records(body[pos + 8 : pos + 8 + size]):
                if rop == 0x03:
                    (sid,) = struct.unpack_from("<H", rec, 0)
                    schemas[sid], pos_enc = _string(rec, 2)
                    encoding, pos_data = _string(rec, pos_enc)
                    text, _ = _string(rec, pos_data)  # uint32 length + bytes, as a string
                    definitions[schemas[sid]] = text if encoding == "ros2msg" else None
                elif rop == 0x04:
                    cid, sid = struct.unpack_from("<HH", rec, 0)
                    topic, _ = _string(rec, 4)
                    channels[cid] = (topic, schemas[sid])
                elif rop == 0x05:
                    cid, _, log_time, _ = struct.unpack_from("<HIQQ", rec, 0)
                    messages.append((cid, log_time, bytes(rec[22:])))
    store = typestore if typestore is not None else _recorded_typestore(definitions, src)
    counts: dict[str, int] = {}
    with BagWriter(dst, store) as out:
        for _, (topic, msgtype) in sorted(channels.items()):
            out.add_topic(topic, msgtype)
        for cid, stamp, raw in sorted(messages, key=lambda m: m[1]):
            topic = channels[cid][0]
            out.write(topic, stamp, raw)
            counts[topic] = counts.get(topic, 0) + 1
    return counts
