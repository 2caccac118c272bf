"""A receiver's check of signed envelopes: whom it trusts, what is fresh, what is too much.

:meth:`Verifier.verify` takes an envelope's bytes and the receiver's time and answers a
:class:`VerifyResult`. The checks run cheapest first and the first that fails names the
reason; every check that needs no signature runs before the signature's, so a flood of
forgeries or replays costs a dictionary look-up and a token, not an Ed25519 verification:

1. ``MALFORMED``: not an envelope (:func:`~l2f_core.trust.envelope.parse`), or a payload
   over ``max_payload_bytes``;
2. ``REVOKED``: the sender's id or the signing key is on the revocation list;
3. ``UNKNOWN_KEY``: the signing key (its ``key_id``) is not on the trust list;
4. ``ID_MISMATCH``: the key belongs to another UAS than the sender the envelope names;
5. ``RATE_LIMITED``: the sender's token bucket is empty (``rate_hz``, ``burst``);
6. ``STALE`` / ``FUTURE``: the stamp is more than ``window_s`` behind the receiver's time
   or more than ``future_tolerance_s`` ahead of it;
7. ``REPLAY``: an epoch older than the sender's newest accepted one, or a sequence not
   above the last accepted one of that kind within the epoch;
8. ``BAD_SIGNATURE``: the Ed25519 signature does not verify under the trusted key.

Only an accepted envelope changes the sender's (epoch, sequence); a higher epoch starts
the sequence afresh (the sender restarted). Sequences are tracked per kind, so a reordering
between the look-ahead and the proposal streams drops nothing. Buckets and sequence state
exist only for UAS of the trust list, so neither grows with what an attacker sends. The
bucket is charged under the sender's claimed id before anything is verified: a flood under
a member's id can crowd out that member's genuine messages at the receiver, never get one
of its own accepted.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

from l2f_core.trust.envelope import Envelope, EnvelopeError, MessageKind, key_id, parse
from l2f_core.trust.keystore import TrustList


@dataclass(frozen=True)
class TrustParams:
    """A receiver's limits.

    Attributes
    ----------
    window_s : float
        An envelope stamped more than this before the receiver's time is ``STALE`` [s].
    future_tolerance_s : float
        An envelope stamped more than this after the receiver's time is ``FUTURE`` [s]:
        the clock offset and jitter tolerated between sender and receiver.
    rate_hz : float
        Sustained envelopes per second accepted for checking from one sender [1/s], all
        kinds together.
    burst : int
        Envelopes one sender may send at once above ``rate_hz`` (the bucket's depth).
    max_payload_bytes : int
        Larger payloads are ``MALFORMED`` [bytes].
    """

    window_s: float = 1.0
    future_tolerance_s: float = 0.25
    rate_hz: float = 50.0
    burst: int = 25
    max_payload_bytes: int = 65536

    def __post_init__(self) -> None:
        for name in ("window_s", "rate_hz"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"TrustParams.{name} must be a finite number > 0, got {value!r}")
        tol = self.future_tolerance_s
        if not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol >= 0):
            raise ValueError(
                f"TrustParams.future_tolerance_s must be a finite number >= 0, got {tol!r}"
            )
        for name in ("burst", "max_payload_bytes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"TrustParams.{name} must be an integer >= 1, got {value!r}")


class Status(enum.Enum):
    """What :meth:`Verifier.verify` made of an envelope: accepted, or why not."""

    ACCEPTED = "accepted"
    MALFORMED = "malformed"
    REVOKED = "revoked"
    UNKNOWN_KEY = "unknown_key"
    ID_MISMATCH = "id_mismatch"
    RATE_LIMITED = "rate_limited"
    STALE = "stale"
    FUTURE = "future"
    REPLAY = "replay"
    BAD_SIGNATURE = "bad_signature"


@dataclass(frozen=True)
class VerifyResult:
    """An envelope's verdict; ``envelope`` is None only when it could not be parsed."""

    status: Status
    envelope: Envelope | None = None
    detail: str = ""

    @property
    def accepted(self) -> bool:
        return self.status is Status.ACCEPTED


class _Bucket:
    """A token bucket: ``burst`` deep, refilled at ``rate`` tokens per second."""

    __slots__ = ("tokens", "last")

    def __init__(self, burst: int, now: float) -> None:
        self.tokens = float(burst)
        self.last = now

    def take(self, now: float, rate: float, burst: int) -> bool:
        # a clock that steps back (a simulation restarted) refills nothing
        self.tokens = min(float(burst), self.tokens + max(0.0, now - self.last) * rate)
        self.last = max(self.last, now)
        if self.tokens < 1.0:
            return False
        self.tokens -= 1.0
        return True


class Verifier:
    """Checks envelopes against a :class:`TrustList` under :class:`TrustParams`.

    ``counts`` holds how many envelopes ended in each :class:`Status`;
    ``signatures_checked`` how many Ed25519 verifications were run.
    """

    def __init__(self, trust: TrustList, params: TrustParams | None = None) -> None:
        self.trust = trust
        self.params = params or TrustParams()
        self._keys = {
            u: Ed25519PublicKey.from_public_bytes(k) for u, k in trust.public_keys.items()
        }
        self._owner = {key_id(k): u for u, k in trust.public_keys.items()}
        self._revoked_kids = {key_id(k) for k in trust.revoked_keys}
        self._buckets: dict[int, _Bucket] = {}
        self._last: dict[tuple[int, MessageKind], tuple[int, int]] = {}
        self.counts = dict.fromkeys(Status, 0)
        self.signatures_checked = 0

    def counts_by_name(self) -> dict[str, int]:
        """``counts`` keyed by each status' value (for logs and JSON)."""
        return {s.value: n for s, n in self.counts.items()}

    def _result(self, status: Status, env: Envelope | None, detail: str = "") -> VerifyResult:
        self.counts[status] += 1
        return VerifyResult(status, env, detail)

    def verify(self, data: bytes, now: float) -> VerifyResult:
        """The verdict on one envelope received at the receiver's time ``now`` [s]."""
        p = self.params
        try:
            env = parse(data, p.max_payload_bytes)
        except EnvelopeError as exc:
            return self._result(Status.MALFORMED, None, str(exc))
        sender, kid = env.sender, env.key_id
        if sender in self.trust.revoked_ids or kid in self._revoked_kids:
            return self._result(Status.REVOKED, env, f"sender {sender} or its key is revoked")
        owner = self._owner.get(kid)
        if owner is None:
            return self._result(Status.UNKNOWN_KEY, env, f"key {kid.hex()} is not trusted")
        if owner != sender:
            return self._result(
                Status.ID_MISMATCH, env, f"key of UAS {owner} signs as UAS {sender}"
            )
        bucket = self._buckets.get(sender)
        if bucket is None:
            bucket = self._buckets[sender] = _Bucket(p.burst, now)
        if not bucket.take(now, p.rate_hz, p.burst):
            return self._result(Status.RATE_LIMITED, env, f"UAS {sender} over {p.rate_hz}/s")
        age = now - env.stamp
        if age > p.window_s:
            return self._result(Status.STALE, env, f"stamp {age:.3f} s old")
        if -age > p.future_tolerance_s:
            return self._result(Status.FUTURE, env, f"stamp {-age:.3f} s ahead")
        last = self._last.get((sender, env.kind))
        if last is not None:
            epoch, seq = last
            if env.epoch < epoch:
                return self._result(Status.REPLAY, env, f"epoch {env.epoch} older than {epoch}")
            if env.epoch == epoch and env.sequence <= seq:
                return self._result(Status.REPLAY, env, f"sequence {env.sequence} not above {seq}")
        self.signatures_checked += 1
        try:
            self._keys[sender].verify(env.signature, env.signed_bytes)
        except InvalidSignature:
            return self._result(Status.BAD_SIGNATURE, env, f"signature of UAS {sender} fails")
        self._last[(sender, env.kind)] = (env.epoch, env.sequence)
        return self._result(Status.ACCEPTED, env)
