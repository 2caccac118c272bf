"""The signed envelope: its documented layout, its signature, bad fields refused."""

from __future__ import annotations

import math
import struct

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from l2f_core.trust.envelope import (
    OVERHEAD_BYTES,
    EnvelopeError,
    MessageKind,
    Signer,
    key_id,
    parse,
    sign,
    start_epoch,
)

PAYLOAD = bytes(range(256)) * 2


def _signed(key, **over):
    payload = over.pop("payload", PAYLOAD)
    fields = dict(kind=MessageKind.PROPOSAL, sender=7, epoch=1234, sequence=2**40 + 3, stamp=12.5)
    fields.update(over)
    return sign(key, payload=payload, **fields)


def test_layout_is_the_documented_one_and_the_signature_covers_the_rest():
    key = Ed25519PrivateKey.generate()
    data = _signed(key)
    assert len(data) == len(PAYLOAD) + OVERHEAD_BYTES == len(PAYLOAD) + 100
    # offsets of the table in envelope.py's docstring, read independently of HEADER
    assert data[0:2] == b"LF" and data[2] == 1 and data[3] == MessageKind.PROPOSAL
    assert struct.unpack_from("<I", data, 4)[0] == 7
    assert struct.unpack_from("<I", data, 8)[0] == 1234
    assert struct.unpack_from("<Q", data, 12)[0] == 2**40 + 3
    assert struct.unpack_from("<d", data, 20)[0] == 12.5
    pub = key.public_key().public_bytes_raw()
    assert data[28:36] == key_id(pub)
    assert data[36:-64] == PAYLOAD
    key.public_key().verify(data[-64:], data[:-64])  # raises if it does not verify


def test_parse_returns_every_field():
    key = Ed25519PrivateKey.generate()
    env = parse(_signed(key))
    assert (env.kind, env.sender, env.epoch, env.sequence, env.stamp) == (
        MessageKind.PROPOSAL,
        7,
        1234,
        2**40 + 3,
        12.5,
    )
    assert env.payload == PAYLOAD and len(env.signature) == 64
    assert env.to_bytes() == _signed(key)  # Ed25519 is deterministic


def test_an_empty_payload_is_an_envelope():
    env = parse(_signed(Ed25519PrivateKey.generate(), payload=b""))
    assert env.payload == b""


@pytest.mark.parametrize(
    ("field", "value", "words"),
    [
        ("kind", 9, "kind must be one of [1, 2, 3], got 9"),
        ("sender", -1, "sender must be an integer in [0, 4294967295], got -1"),
        ("epoch", 2**32, "epoch must be an integer in [0, 4294967295], got 4294967296"),
        ("sequence", 2**64, "sequence must be an integer in [0, 18446744073709551615]"),
        ("sequence", 1.5, "sequence must be an integer"),
        ("stamp", math.nan, "stamp must be a finite time in seconds, got nan"),
        ("stamp", math.inf, "stamp must be a finite time in seconds, got inf"),
    ],
)
def test_sign_refuses_a_bad_field_naming_it(field, value, words):
    with pytest.raises(EnvelopeError, match=words.replace("[", r"\[").replace("]", r"\]")):
        _signed(Ed25519PrivateKey.generate(), **{field: value})


def _patched(data: bytes, offset: int, raw: bytes) -> bytes:
    out = bytearray(data)
    out[offset : offset + len(raw)] = raw
    return bytes(out)


@pytest.mark.parametrize(
    ("patch", "words"),
    [
        (lambda d: d[:99], "envelope of 99 bytes is shorter than 100"),
        (lambda d: _patched(d, 0, b"XX"), "magic must be b'LF', got b'XX'"),
        (lambda d: _patched(d, 2, b"\x02"), "version must be 1, got 2"),
        (lambda d: _patched(d, 3, b"\x00"), r"kind must be one of \[1, 2, 3\], got 0"),
        (lambda d: _patched(d, 20, struct.pack("<d", math.nan)), "stamp must be finite"),
    ],
)
def test_parse_refuses_what_is_not_an_envelope(patch, words):
    data = _signed(Ed25519PrivateKey.generate())
    with pytest.raises(EnvelopeError, match=words):
        parse(patch(data))


def test_parse_refuses_a_payload_over_the_limit():
    data = _signed(Ed25519PrivateKey.generate())
    with pytest.raises(EnvelopeError, match="payload of 512 bytes exceeds max_payload_bytes 511"):
        parse(data, max_payload_bytes=511)
    assert parse(data, max_payload_bytes=512).payload == PAYLOAD


def test_a_signer_counts_each_kind_on_its_own():
    signer = Signer(Ed25519PrivateKey.generate(), uas_id=3, epoch=77)
    seqs = [
        parse(signer.sign(kind, b"x", 1.0)).sequence
        for kind in (MessageKind.LOOKAHEAD, MessageKind.LOOKAHEAD, MessageKind.OUTCOME)
    ]
    assert seqs == [0, 1, 0]
    env = parse(signer.sign(MessageKind.LOOKAHEAD, b"x", 1.0))
    assert (env.sender, env.epoch, env.sequence) == (3, 77, 2)


def test_start_epoch_is_whole_seconds_and_refuses_what_u32_cannot_hold():
    assert start_epoch(1_798_000_000.9) == 1_798_000_000
    with pytest.raises(EnvelopeError, match="epoch"):
        start_epoch(2.0**32)


def test_key_id_needs_a_raw_public_key():
    with pytest.raises(ValueError, match="public_key must be 32 raw bytes, got 31"):
        key_id(b"\0" * 31)
