"""The receiver's check: every rejection reason from a crafted message, state, rate limits."""

from __future__ import annotations

import math

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from hypothesis import given
from hypothesis import strategies as st

from l2f_core.trust.envelope import MessageKind, Signer, key_id, sign
from l2f_core.trust.keystore import TrustList
from l2f_core.trust.verifier import Status, TrustParams, Verifier

LA = MessageKind.LOOKAHEAD
PAYLOAD = b"\x01" * (21 * 3 * 8)  # a look-ahead's positions: 21 steps x 3 float64
NOW = 100.0
_KEY = Ed25519PrivateKey.generate()


@pytest.fixture(scope="module")
def keys():
    return {u: Ed25519PrivateKey.generate() for u in (1, 2, 3)}


def _pub(key) -> bytes:
    return key.public_key().public_bytes_raw()


def _trust(keys, revoked_ids=(), revoked_keys=()) -> TrustList:
    return TrustList({u: _pub(k) for u, k in keys.items()}, frozenset(revoked_ids),
                     frozenset(revoked_keys))  # fmt: skip


def _msg(key, sender=1, epoch=10, sequence=0, stamp=NOW, kind=LA, payload=PAYLOAD) -> bytes:
    return sign(key, kind=kind, sender=sender, epoch=epoch, sequence=sequence, stamp=stamp,
                payload=payload)  # fmt: skip


_GENUINE = _msg(_KEY)


def _flip(data: bytes, offset: int, bit: int = 0) -> bytes:
    out = bytearray(data)
    out[offset] ^= 1 << bit
    return bytes(out)


def test_a_signed_message_round_trips(keys):
    v = Verifier(_trust(keys))
    res = v.verify(Signer(keys[2], 2, 10).sign(LA, PAYLOAD, NOW), NOW + 0.05)
    assert res.accepted and res.status is Status.ACCEPTED
    assert (res.envelope.sender, res.envelope.epoch, res.envelope.payload) == (2, 10, PAYLOAD)
    assert v.counts[Status.ACCEPTED] == 1 and v.signatures_checked == 1


def test_a_key_outside_the_trust_list_is_unknown(keys):
    v = Verifier(_trust(keys))
    res = v.verify(_msg(Ed25519PrivateKey.generate()), NOW)
    assert res.status is Status.UNKNOWN_KEY and v.signatures_checked == 0


def test_a_forgery_under_a_members_key_id_fails_its_signature(keys):
    attacker = Ed25519PrivateKey.generate()
    forged = bytearray(_msg(attacker))
    forged[28:36] = key_id(_pub(keys[1]))  # names UAS 1's key, signed with its own
    forged[-64:] = attacker.sign(bytes(forged[:-64]))
    v = Verifier(_trust(keys))
    assert v.verify(bytes(forged), NOW).status is Status.BAD_SIGNATURE
    assert v.signatures_checked == 1


@pytest.mark.parametrize(
    ("offset", "bit", "where"),
    [(8, 0, "epoch"), (12, 0, "sequence"), (20, 0, "stamp's last mantissa bit"), (3, 1, "kind"),
     (36, 0, "payload's first byte"), (-65, 7, "payload's last byte"),
     (-64, 0, "signature's first byte"), (-1, 7, "signature's last byte")],
)  # fmt: skip
def test_a_flipped_bit_anywhere_fails_the_signature(keys, offset, bit, where):
    good = _msg(keys[1])
    v = Verifier(_trust(keys))
    res = v.verify(_flip(good, offset % len(good), bit), NOW)
    assert res.status is Status.BAD_SIGNATURE, where
    # the rejected copy left no state behind: the genuine message is still accepted
    assert v.verify(good, NOW).accepted


def test_an_id_claiming_another_members_key_is_a_mismatch(keys):
    v = Verifier(_trust(keys))
    res = v.verify(_msg(keys[2], sender=1), NOW)  # UAS 2's key, genuine signature, id 1
    assert res.status is Status.ID_MISMATCH and "key of UAS 2 signs as UAS 1" in res.detail
    assert v.signatures_checked == 0


def test_replays_within_an_epoch_are_rejected(keys):
    v = Verifier(_trust(keys))
    first, later = _msg(keys[1], sequence=5), _msg(keys[1], sequence=4)
    assert v.verify(first, NOW).accepted
    assert v.verify(first, NOW + 0.1).status is Status.REPLAY  # the same bytes again
    res = v.verify(later, NOW + 0.1)
    assert res.status is Status.REPLAY and "sequence 4 not above 5" in res.detail
    assert v.verify(_msg(keys[1], sequence=6), NOW + 0.1).accepted


def test_an_older_epoch_is_a_replay_and_a_newer_one_restarts_the_sequence(keys):
    v = Verifier(_trust(keys))
    assert v.verify(_msg(keys[1], epoch=10, sequence=50), NOW).accepted
    res = v.verify(_msg(keys[1], epoch=9, sequence=900), NOW)
    assert res.status is Status.REPLAY and "epoch 9 older than 10" in res.detail
    assert v.verify(_msg(keys[1], epoch=11, sequence=0), NOW).accepted  # the sender restarted
    assert v.verify(_msg(keys[1], epoch=10, sequence=51), NOW).status is Status.REPLAY


def test_sequences_are_tracked_per_kind(keys):
    v = Verifier(_trust(keys))
    assert v.verify(_msg(keys[1], sequence=7, kind=LA), NOW).accepted
    assert v.verify(_msg(keys[1], sequence=0, kind=MessageKind.PROPOSAL), NOW).accepted
    assert v.verify(_msg(keys[1], sequence=7, kind=LA), NOW).status is Status.REPLAY


def test_stale_and_future_stamps_are_rejected_at_their_limits(keys):
    p = TrustParams(window_s=1.0, future_tolerance_s=0.25)
    v = Verifier(_trust(keys), p)
    assert v.verify(_msg(keys[1], sequence=0, stamp=NOW - 1.01), NOW).status is Status.STALE
    assert v.verify(_msg(keys[1], sequence=1, stamp=NOW + 0.26), NOW).status is Status.FUTURE
    assert v.verify(_msg(keys[1], sequence=2, stamp=NOW - 0.99), NOW).accepted
    assert v.verify(_msg(keys[1], sequence=3, stamp=NOW + 0.24), NOW).accepted
    assert v.signatures_checked == 2


def test_revoked_ids_and_revoked_keys_are_rejected(keys):
    v = Verifier(_trust(keys, revoked_ids={2}, revoked_keys={_pub(keys[3])}))
    assert v.verify(_msg(keys[2], sender=2), NOW).status is Status.REVOKED
    assert v.verify(_msg(keys[3], sender=3), NOW).status is Status.REVOKED
    assert v.verify(_msg(keys[3], sender=1), NOW).status is Status.REVOKED  # not a mismatch
    assert v.verify(_msg(keys[1], sender=1), NOW).accepted
    assert v.signatures_checked == 1


def test_a_flood_is_rate_limited_before_any_signature_is_checked(keys):
    p = TrustParams(rate_hz=10.0, burst=5)
    v = Verifier(_trust(keys), p)
    signer = Signer(keys[1], 1, 10)
    flood = [signer.sign(LA, PAYLOAD, NOW) for _ in range(1000)]  # genuine, fresh sequences
    results = [v.verify(m, NOW) for m in flood]
    assert sum(r.accepted for r in results) == 5
    assert v.counts[Status.RATE_LIMITED] == 995
    assert v.signatures_checked == 5  # the 995 cost no verification
    # a second later the bucket holds rate_hz tokens again
    later = [v.verify(signer.sign(LA, PAYLOAD, NOW + 1.0), NOW + 1.0) for _ in range(20)]
    assert sum(r.accepted for r in later) == 5  # the bucket is never deeper than burst
    assert v.verify(_msg(keys[2], sender=2), NOW + 1.0).accepted  # other senders unaffected


def test_a_flood_of_forgeries_costs_at_most_burst_plus_rate_verifications(keys):
    attacker = Ed25519PrivateKey.generate()
    p = TrustParams(rate_hz=20.0, burst=10)
    v = Verifier(_trust(keys), p)
    for i in range(2000):  # 1,000 messages/s for 2 s under UAS 1's key id
        forged = bytearray(_msg(attacker, sequence=i, stamp=NOW + i / 1000))
        forged[28:36] = key_id(_pub(keys[1]))
        forged[-64:] = attacker.sign(bytes(forged[:-64]))
        v.verify(bytes(forged), NOW + i / 1000)
    assert v.counts[Status.ACCEPTED] == 0
    assert v.signatures_checked == v.counts[Status.BAD_SIGNATURE]
    assert v.signatures_checked <= 10 + math.ceil(20.0 * 2.0)
    assert v.counts[Status.RATE_LIMITED] == 2000 - v.signatures_checked


def test_malformed_input_is_counted_not_raised(keys):
    v = Verifier(_trust(keys), TrustParams(max_payload_bytes=100))
    assert v.verify(b"", NOW).status is Status.MALFORMED
    assert v.verify(b"\xff" * 300, NOW).status is Status.MALFORMED
    res = v.verify(_msg(keys[1]), NOW)  # 504-byte payload
    assert res.status is Status.MALFORMED and "exceeds max_payload_bytes 100" in res.detail
    assert res.envelope is None


def test_counts_hold_one_entry_per_verdict(keys):
    v = Verifier(_trust(keys, revoked_ids={3}))
    v.verify(_msg(keys[1], sequence=1), NOW)  # accepted
    v.verify(_msg(keys[1], sequence=1), NOW)  # replay
    v.verify(_msg(keys[3], sender=3), NOW)  # revoked
    v.verify(_msg(keys[1], sequence=2, stamp=NOW + 5), NOW)  # future
    counts = v.counts_by_name()
    assert set(counts) == {s.value for s in Status}
    assert {k: n for k, n in counts.items() if n} == {
        "accepted": 1,
        "replay": 1,
        "revoked": 1,
        "future": 1,
    }


@pytest.mark.parametrize(
    ("field", "value", "words"),
    [
        ("window_s", 0.0, "TrustParams.window_s must be a finite number > 0, got 0.0"),
        ("window_s", math.inf, "TrustParams.window_s must be a finite number > 0, got inf"),
        ("rate_hz", -1.0, "TrustParams.rate_hz must be a finite number > 0, got -1.0"),
        ("future_tolerance_s", -0.1, "future_tolerance_s must be a finite number >= 0, got -0.1"),
        ("burst", 0, "TrustParams.burst must be an integer >= 1, got 0"),
        ("burst", 2.5, "TrustParams.burst must be an integer >= 1, got 2.5"),
        ("max_payload_bytes", True, "TrustParams.max_payload_bytes must be an integer >= 1"),
    ],
)
def test_params_refuse_a_bad_value_naming_field_and_value(field, value, words):
    with pytest.raises(ValueError, match=words):
        TrustParams(**{field: value})


@given(st.binary(max_size=400))
def test_arbitrary_bytes_get_a_verdict_never_an_exception(data):
    keys = {1: _KEY}
    res = Verifier(_trust(keys)).verify(data, NOW)
    assert res.status is not Status.ACCEPTED


@given(st.lists(st.tuples(st.integers(0, 36 + 504 + 63), st.integers(0, 7)), min_size=1,
                max_size=4, unique=True))  # fmt: skip
def test_no_altered_copy_of_a_genuine_message_is_accepted(flips):
    data = _GENUINE
    for offset, bit in flips:
        data = _flip(data, offset, bit)
    res = Verifier(_trust({1: _KEY})).verify(data, NOW)
    assert res.status is not Status.ACCEPTED
