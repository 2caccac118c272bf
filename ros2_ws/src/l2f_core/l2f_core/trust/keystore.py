"""The fleet keystore on disk: one Ed25519 key per UAS, the trust list and the revocations.

Layout of a keystore directory (mode 0700)::

    uas_<id>.pem    the private key of UAS <id>: PKCS#8 PEM, unencrypted (or 32 raw bytes),
                    mode 0600
    trust.json      {"<id>": "<public key, 64 hex digits>", ...}, mode 0644
    revoked.json    {"uas_ids": [<id>, ...], "public_keys": ["<hex>", ...]}, mode 0644

A vehicle needs its own ``uas_<id>.pem`` and the two lists; a receiver that only checks
needs the lists alone. Loading refuses, as ssh does, a private key that others can read
and a directory or list that others can write: either would let someone else sign
for the UAS or change whom it trusts.
"""

from __future__ import annotations

import json
import os
import re
import stat
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from l2f_core.files import atomic_write_bytes, atomic_write_text
from l2f_core.trust.envelope import U32_MAX, Signer

TRUST_FILE = "trust.json"
REVOKED_FILE = "revoked.json"
DIR_MODE = 0o700
KEY_MODE = 0o600
LIST_MODE = 0o644
_KEY_FILE = re.compile(r"^uas_(\d+)\.pem$")
_HEX_KEY = re.compile(r"^[0-9a-f]{64}$")


class KeystoreError(ValueError):
    """A keystore that cannot be written or loaded; the message names the file and field."""


def private_key_path(directory, uas_id: int) -> Path:
    """Where UAS ``uas_id``'s private key lies in a keystore directory."""
    return Path(directory) / f"uas_{uas_id}.pem"


def check_uas_ids(uas_ids: Iterable[int], what: str = "uas_ids") -> tuple[int, ...]:
    """``uas_ids`` as a sorted tuple, or ``ValueError``: ids in [1, 2^32 - 1], no repeats."""
    ids = list(uas_ids)
    if not ids:
        raise ValueError(f"{what} must name at least one UAS, got none")
    for u in ids:
        if isinstance(u, bool) or not isinstance(u, int) or not 1 <= u <= U32_MAX:
            raise ValueError(f"{what}: a UAS id is an integer in [1, {U32_MAX}], got {u!r}")
    repeated = sorted({u for u in ids if ids.count(u) > 1})
    if repeated:
        raise ValueError(f"{what}: UAS ids {repeated} appear more than once")
    return tuple(sorted(ids))


@dataclass(frozen=True)
class TrustList:
    """Whom a receiver believes: raw public keys per UAS id, and what is revoked."""

    public_keys: Mapping[int, bytes]
    revoked_ids: frozenset[int] = frozenset()
    revoked_keys: frozenset[bytes] = frozenset()

    def __post_init__(self) -> None:
        object.__setattr__(self, "public_keys", MappingProxyType(dict(self.public_keys)))


@dataclass(frozen=True)
class Keystore:
    """A loaded keystore: the trust list and, for a vehicle, its own private key."""

    directory: Path
    trust: TrustList
    uas_id: int | None = None
    private_key: Ed25519PrivateKey | None = field(default=None, repr=False, compare=False)

    def signer(self, epoch: int) -> Signer:
        """A :class:`~l2f_core.trust.envelope.Signer` of this UAS for a process of ``epoch``."""
        if self.private_key is None or self.uas_id is None:
            raise KeystoreError(f"keystore {str(self.directory)!r} was loaded without a UAS key")
        return Signer(self.private_key, self.uas_id, epoch)


@dataclass(frozen=True)
class Written:
    """What :func:`init_keystore` or :func:`revoke` wrote."""

    directory: Path
    written: tuple[Path, ...]
    removed: tuple[Path, ...] = ()
    uas_ids: tuple[int, ...] = ()


def _public_hex(key: Ed25519PrivateKey) -> str:
    return key.public_key().public_bytes_raw().hex()


def _prepare_directory(d: Path, overwrite: bool) -> list[Path]:
    """Create ``d`` (0700) or check it may hold the keystore; the old key files in it."""
    if d.exists() and not d.is_dir():
        raise KeystoreError(f"keystore path {str(d)!r} exists and is not a directory")
    d.mkdir(parents=True, exist_ok=True)
    entries = [p for p in d.iterdir() if not p.name.startswith(".")]
    ours = [p for p in entries if p.name in (TRUST_FILE, REVOKED_FILE) or _KEY_FILE.match(p.name)]
    foreign = sorted(p.name for p in entries if p not in ours)
    if foreign:
        raise KeystoreError(
            f"directory {str(d)!r} is not empty and not a keystore (it holds {foreign[:5]}); "
            "give an empty directory or one that does not exist"
        )
    if ours and not overwrite:
        raise KeystoreError(
            f"directory {str(d)!r} already holds a keystore ({sorted(p.name for p in ours)[:5]}); "
            "refusing to overwrite it (--force replaces every key in it)"
        )
    os.chmod(d, DIR_MODE)
    return [p for p in ours if _KEY_FILE.match(p.name)]


def init_keystore(directory, uas_ids: Iterable[int], overwrite: bool = False) -> Written:
    """Write a keystore for ``uas_ids``: generated keys, their trust list, no revocations.

    An existing keystore in ``directory`` is refused unless ``overwrite``; then every key in
    it is replaced and keys of UAS not in ``uas_ids`` are removed. The trust list is written
    last, so a directory with a ``trust.json`` holds a complete keystore.
    """
    try:
        ids = check_uas_ids(uas_ids)
    except ValueError as exc:
        raise KeystoreError(str(exc)) from None
    d = Path(directory)
    old_keys = _prepare_directory(d, overwrite)
    written, trust = [], {}
    for u in ids:
        key = Ed25519PrivateKey.generate()
        pem = key.private_bytes(
            serialization.Encoding.PEM,
            serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption(),
        )
        # mode 0600 from before the first byte lands
        written.append(atomic_write_bytes(private_key_path(d, u), pem, KEY_MODE))
        trust[str(u)] = _public_hex(key)
    removed = []
    for p in old_keys:
        if p not in written:
            p.unlink()
            removed.append(p)
    empty = {"uas_ids": [], "public_keys": []}
    written.append(_write_json(d / REVOKED_FILE, empty))
    written.append(_write_json(d / TRUST_FILE, trust))
    return Written(d, tuple(written), tuple(removed), ids)


def _write_json(path: Path, obj) -> Path:
    return atomic_write_text(path, json.dumps(obj, indent=2) + "\n", LIST_MODE)


def _check_not_writable_by_others(path: Path, what: str) -> None:
    mode = stat.S_IMODE(path.stat().st_mode)
    if mode & 0o022:
        raise KeystoreError(
            f"{what} {str(path)!r} has mode {mode:04o}: group or others can write it, and "
            f"with it change whom the fleet trusts (chmod go-w {str(path)!r})"
        )


def _read_json(path: Path):
    if not path.is_file():
        raise KeystoreError(f"keystore file {str(path)!r} is missing")
    _check_not_writable_by_others(path, "keystore file")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise KeystoreError(f"file {str(path)!r} is not JSON: {exc}") from None


def _uas_id(text, path: Path, what: str) -> int:
    ok = isinstance(text, int) and not isinstance(text, bool)
    if isinstance(text, str) and text.isdigit() and text.isascii():
        text, ok = int(text), True
    if not ok or not 1 <= text <= U32_MAX:
        raise KeystoreError(
            f"file {str(path)!r}: {what} {text!r} is not a UAS id in [1, {U32_MAX}]"
        )
    return text


def _public_key(text, path: Path, what: str) -> bytes:
    if not isinstance(text, str) or not _HEX_KEY.match(text):
        raise KeystoreError(
            f"file {str(path)!r}: {what} must be a public key of 64 lower-case hex digits, "
            f"got {text!r}"
        )
    return bytes.fromhex(text)


def load_trust(directory) -> TrustList:
    """The trust list and revocations of a keystore directory, every field checked."""
    d = Path(directory)
    if not d.is_dir():
        raise KeystoreError(f"keystore directory {str(d)!r} does not exist")
    _check_not_writable_by_others(d, "keystore directory")
    tpath, rpath = d / TRUST_FILE, d / REVOKED_FILE
    raw = _read_json(tpath)
    if not isinstance(raw, dict) or not raw:
        raise KeystoreError(f"file {str(tpath)!r} must be an object of UAS id -> public key")
    keys, owner = {}, {}
    for name, value in raw.items():
        u = _uas_id(name, tpath, "key")
        if u in keys:
            raise KeystoreError(f"file {str(tpath)!r}: UAS {u} is listed twice ({name!r})")
        k = _public_key(value, tpath, f"field {name!r}")
        if k in owner:
            raise KeystoreError(f"file {str(tpath)!r}: UAS {owner[k]} and UAS {u} share one key")
        keys[u], owner[k] = k, u
    rev = _read_json(rpath)
    if not isinstance(rev, dict) or set(rev) != {"uas_ids", "public_keys"}:
        raise KeystoreError(
            f"file {str(rpath)!r} must be an object with exactly the fields 'uas_ids' and "
            f"'public_keys', got {sorted(rev) if isinstance(rev, dict) else type(rev).__name__}"
        )
    for name in ("uas_ids", "public_keys"):
        if not isinstance(rev[name], list):
            raise KeystoreError(f"file {str(rpath)!r}: field {name!r} must be a list")
    ids = frozenset(_uas_id(u, rpath, "entry of 'uas_ids'") for u in rev["uas_ids"])
    pubs = frozenset(_public_key(k, rpath, "entry of 'public_keys'") for k in rev["public_keys"])
    return TrustList(keys, ids, pubs)


def _load_private(path: Path) -> Ed25519PrivateKey:
    if not path.is_file():
        raise KeystoreError(f"private key {str(path)!r} is missing")
    mode = stat.S_IMODE(path.stat().st_mode)
    if mode & 0o077:
        raise KeystoreError(
            f"private key {str(path)!r} has mode {mode:04o}: it must be accessible by its "
            f"owner only, or anyone else there can sign for the UAS (chmod 600 {str(path)!r})"
        )
    data = path.read_bytes()
    if len(data) == 32:
        return Ed25519PrivateKey.from_private_bytes(data)
    try:
        key = serialization.load_pem_private_key(data, password=None)
    except (ValueError, TypeError) as exc:
        raise KeystoreError(
            f"private key {str(path)!r} is neither unencrypted PEM nor 32 raw bytes: {exc}"
        ) from None
    if not isinstance(key, Ed25519PrivateKey):
        raise KeystoreError(f"private key {str(path)!r} is a {type(key).__name__}, not Ed25519")
    return key


def load_keystore(directory, uas_id: int | None = None) -> Keystore:
    """A keystore directory's lists and, with ``uas_id``, that UAS' private key.

    The private key must match the trust list's public key of ``uas_id``.
    """
    d = Path(directory)
    trust = load_trust(d)
    if uas_id is None:
        return Keystore(d, trust)
    if uas_id not in trust.public_keys:
        raise KeystoreError(
            f"file {str(d / TRUST_FILE)!r} has no key for UAS {uas_id} "
            f"(it holds {sorted(trust.public_keys)})"
        )
    path = private_key_path(d, uas_id)
    key = _load_private(path)
    if key.public_key().public_bytes_raw() != trust.public_keys[uas_id]:
        raise KeystoreError(
            f"private key {str(path)!r} does not match field {str(uas_id)!r} of "
            f"{str(d / TRUST_FILE)!r}"
        )
    return Keystore(d, trust, uas_id, key)


def revoke(directory, uas_ids: Iterable[int]) -> Written:
    """Add ``uas_ids`` and their public keys to the keystore's revocation list."""
    d = Path(directory)
    try:
        ids = check_uas_ids(uas_ids)
    except ValueError as exc:
        raise KeystoreError(str(exc)) from None
    trust = load_trust(d)
    unknown = [u for u in ids if u not in trust.public_keys]
    if unknown:
        raise KeystoreError(
            f"file {str(d / TRUST_FILE)!r} has no key for UAS {unknown} "
            f"(it holds {sorted(trust.public_keys)})"
        )
    revoked_ids = sorted(trust.revoked_ids | set(ids))
    keys = trust.revoked_keys | {trust.public_keys[u] for u in ids}
    obj = {"uas_ids": revoked_ids, "public_keys": sorted(k.hex() for k in keys)}
    return Written(d, (_write_json(d / REVOKED_FILE, obj),), (), ids)
