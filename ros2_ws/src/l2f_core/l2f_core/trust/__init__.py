"""Signed protocol traffic: the fleet keystore, the signed envelope and the receiver's check.

No rclpy here. :mod:`~l2f_core.trust.keystore` writes and loads the keys,
:mod:`~l2f_core.trust.envelope` signs and parses messages, :mod:`~l2f_core.trust.verifier`
accepts or rejects them with a reason; ``./l2f keys`` (:mod:`~l2f_core.trust.keys_cli`)
writes a keystore and revokes keys. The model is described in ``docs/trust.md``.
"""

from l2f_core.trust.envelope import (
    OVERHEAD_BYTES,
    Envelope,
    EnvelopeError,
    MessageKind,
    Signer,
    key_id,
    parse,
    sign,
    start_epoch,
)
from l2f_core.trust.keystore import (
    Keystore,
    KeystoreError,
    TrustList,
    init_keystore,
    load_keystore,
    load_trust,
    revoke,
)
from l2f_core.trust.verifier import Status, TrustParams, Verifier, VerifyResult

__all__ = [
    "OVERHEAD_BYTES",
    "Envelope",
    "EnvelopeError",
    "Keystore",
    "KeystoreError",
    "MessageKind",
    "Signer",
    "Status",
    "TrustList",
    "TrustParams",
    "Verifier",
    "VerifyResult",
    "init_keystore",
    "key_id",
    "load_keystore",
    "load_trust",
    "parse",
    "revoke",
    "sign",
    "start_epoch",
]
