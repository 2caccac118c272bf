"""The signed envelope of a protocol message: its canonical bytes, signing and parsing.

An envelope is one byte string, little-endian, with no padding:

======  ====  ===========  ==========================================================
offset  size  field        meaning
======  ====  ===========  ==========================================================
0       2     magic        ``b"LF"``
2       1     version      :data:`VERSION` (1)
3       1     kind         :class:`MessageKind`: what the payload is
4       4     sender       u32, the sending UAS' id
8       4     epoch        u32, the sender's process start (higher after every restart)
12      8     sequence     u64, the sender's counter of this kind within the epoch
20      8     stamp        f64, the sender's time of the message [s]
28      8     key_id       the first 8 bytes of SHA-256 of the signing public key
36      n     payload      the message itself (n = total - 36 - 64)
36+n    64    signature    Ed25519 over bytes ``[0, 36+n)``
======  ====  ===========  ==========================================================

The signature covers every other byte, so no field can be altered, and the kind is signed
with the payload, so a look-ahead's signature never passes for a proposal's. The payload's
length is what lies between header and signature: the layout has one parse.
"""

from __future__ import annotations

import enum
import hashlib
import math
import struct
from dataclasses import dataclass

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

MAGIC = b"LF"
VERSION = 1
HEADER = struct.Struct("<2sBBIIQd8s")
"""magic, version, kind, sender, epoch, sequence, stamp, key_id (36 bytes)."""
SIGNATURE_BYTES = 64
OVERHEAD_BYTES = HEADER.size + SIGNATURE_BYTES
"""Bytes an envelope adds to its payload (100)."""
KEY_ID_BYTES = 8
U32_MAX = 0xFFFFFFFF
U64_MAX = 0xFFFFFFFFFFFFFFFF


class MessageKind(enum.IntEnum):
    """What an envelope's payload is; signed, so one kind cannot pass for another."""

    LOOKAHEAD = 1
    PROPOSAL = 2
    OUTCOME = 3


_KINDS = [int(k) for k in MessageKind]
_KIND_VALUES = frozenset(_KINDS)


class EnvelopeError(ValueError):
    """Bytes that are not a well-formed envelope (the message names the field)."""


def key_id(public_key: bytes) -> bytes:
    """The 8-byte id of a raw 32-byte Ed25519 public key: the start of its SHA-256."""
    if len(public_key) != 32:
        raise ValueError(f"public_key must be 32 raw bytes, got {len(public_key)}")
    return hashlib.sha256(public_key).digest()[:KEY_ID_BYTES]


@dataclass(frozen=True)
class Envelope:
    """A parsed envelope; ``signed_bytes`` is what the signature covers."""

    kind: MessageKind
    sender: int
    epoch: int
    sequence: int
    stamp: float
    key_id: bytes
    payload: bytes
    signature: bytes
    signed_bytes: bytes

    def to_bytes(self) -> bytes:
        """The envelope as sent."""
        return self.signed_bytes + self.signature


def _check_uint(field: str, value: int, top: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= top:
        raise EnvelopeError(f"{field} must be an integer in [0, {top}], got {value!r}")
    return value


def _header(kind, sender, epoch, sequence, stamp, kid) -> bytes:
    try:
        kind = MessageKind(kind)
    except ValueError:
        raise EnvelopeError(f"kind must be one of {_KINDS}, got {kind!r}") from None
    _check_uint("sender", sender, U32_MAX)
    _check_uint("epoch", epoch, U32_MAX)
    _check_uint("sequence", sequence, U64_MAX)
    stamp = float(stamp)
    if not math.isfinite(stamp):
        raise EnvelopeError(f"stamp must be a finite time in seconds, got {stamp!r}")
    if len(kid) != KEY_ID_BYTES:
        raise EnvelopeError(f"key_id must be {KEY_ID_BYTES} bytes, got {len(kid)}")
    return HEADER.pack(MAGIC, VERSION, int(kind), sender, epoch, sequence, stamp, kid)


def sign(
    private_key: Ed25519PrivateKey,
    *,
    kind: MessageKind,
    sender: int,
    epoch: int,
    sequence: int,
    stamp: float,
    payload: bytes,
) -> bytes:
    """The envelope of ``payload``, signed with ``private_key``."""
    kid = key_id(private_key.public_key().public_bytes_raw())
    return _sign(private_key, kid, kind, sender, epoch, sequence, stamp, payload)


def _sign(private_key, kid, kind, sender, epoch, sequence, stamp, payload) -> bytes:
    signed = _header(kind, sender, epoch, sequence, stamp, kid) + bytes(payload)
    return signed + private_key.sign(signed)


def parse(data: bytes, max_payload_bytes: int | None = None) -> Envelope:
    """The fields of an envelope (its signature not checked), or :class:`EnvelopeError`."""
    data = bytes(data)
    if len(data) < OVERHEAD_BYTES:
        raise EnvelopeError(f"envelope of {len(data)} bytes is shorter than {OVERHEAD_BYTES}")
    magic, version, kind, sender, epoch, sequence, stamp, kid = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise EnvelopeError(f"magic must be {MAGIC!r}, got {magic!r}")
    if version != VERSION:
        raise EnvelopeError(f"version must be {VERSION}, got {version}")
    if kind not in _KIND_VALUES:
        raise EnvelopeError(f"kind must be one of {_KINDS}, got {kind}")
    if not math.isfinite(stamp):
        raise EnvelopeError(f"stamp must be finite, got {stamp!r}")
    n = len(data) - OVERHEAD_BYTES
    if max_payload_bytes is not None and n > max_payload_bytes:
        raise EnvelopeError(f"payload of {n} bytes exceeds max_payload_bytes {max_payload_bytes}")
    cut = len(data) - SIGNATURE_BYTES
    return Envelope(
        kind=MessageKind(kind),
        sender=sender,
        epoch=epoch,
        sequence=sequence,
        stamp=stamp,
        key_id=kid,
        payload=data[HEADER.size : cut],
        signature=data[cut:],
        signed_bytes=data[:cut],
    )


class Signer:
    """One process' signing side: its key, its id, its epoch and a sequence per kind.

    ``epoch`` must grow from one start of the process to the next (:func:`start_epoch`),
    as receivers drop an epoch older than the newest they have accepted.
    """

    def __init__(self, private_key: Ed25519PrivateKey, uas_id: int, epoch: int) -> None:
        self._key = private_key
        self.key_id = key_id(private_key.public_key().public_bytes_raw())
        self.uas_id = _check_uint("uas_id", uas_id, U32_MAX)
        self.epoch = _check_uint("epoch", epoch, U32_MAX)
        self._next = dict.fromkeys(MessageKind, 0)

    def sign(self, kind: MessageKind, payload: bytes, stamp: float) -> bytes:
        """The next envelope of ``kind``: sequence one above the previous one of its kind."""
        kind = MessageKind(kind)
        seq = self._next[kind]
        out = _sign(self._key, self.key_id, kind, self.uas_id, self.epoch, seq, stamp, payload)
        self._next[kind] = seq + 1
        return out


def start_epoch(wall_time_s: float) -> int:
    """The epoch of a process started at ``wall_time_s`` (Unix time): whole seconds, u32.

    Grows with every restart that is at least a second after the previous start; u32
    seconds last until 2106.
    """
    epoch = int(wall_time_s)
    return _check_uint("epoch (whole seconds of wall_time_s)", epoch, U32_MAX)
