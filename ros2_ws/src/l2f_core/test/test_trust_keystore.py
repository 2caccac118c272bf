"""The fleet keystore on disk: file modes, refusals, errors naming file and field."""

from __future__ import annotations

import json
import os
import stat

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from l2f_core.trust.envelope import MessageKind, start_epoch
from l2f_core.trust.keystore import (
    KeystoreError,
    init_keystore,
    load_keystore,
    load_trust,
    private_key_path,
    revoke,
)
from l2f_core.trust.verifier import Status, Verifier


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.fixture
def store(tmp_path):
    d = tmp_path / "keys"
    init_keystore(d, [1, 2, 5])
    return d


def test_files_get_their_modes_whatever_the_umask(tmp_path):
    old = os.umask(0)  # the loosest umask: every mode below is set, not inherited
    try:
        out = init_keystore(tmp_path / "keys", [1, 2, 5])
    finally:
        os.umask(old)
    d = out.directory
    assert _mode(d) == 0o700
    assert sorted(p.name for p in d.iterdir()) == [
        "revoked.json",
        "trust.json",
        "uas_1.pem",
        "uas_2.pem",
        "uas_5.pem",
    ]
    for u in (1, 2, 5):
        assert _mode(private_key_path(d, u)) == 0o600
    assert _mode(d / "trust.json") == _mode(d / "revoked.json") == 0o644


def test_a_loaded_key_signs_what_the_trust_list_verifies(store):
    ks = load_keystore(store, 2)
    assert ks.uas_id == 2 and sorted(ks.trust.public_keys) == [1, 2, 5]
    data = ks.signer(start_epoch(1_798_000_000)).sign(MessageKind.OUTCOME, b"ok", 3.0)
    assert Verifier(load_trust(store)).verify(data, 3.0).status is Status.ACCEPTED
    assert "private_key" not in repr(ks)  # a log line of the keystore shows no key


def test_the_trust_list_maps_ids_to_the_keys_written(store):
    trust = json.loads((store / "trust.json").read_text())
    assert sorted(trust) == ["1", "2", "5"]
    for u in (1, 2, 5):
        key = load_keystore(store, u).private_key
        assert trust[str(u)] == key.public_key().public_bytes_raw().hex()
    assert json.loads((store / "revoked.json").read_text()) == {"uas_ids": [], "public_keys": []}


def test_an_existing_keystore_is_not_overwritten_unless_asked(store):
    before = (store / "trust.json").read_text()
    with pytest.raises(KeystoreError, match="already holds a keystore.*refusing to overwrite"):
        init_keystore(store, [1, 2])
    assert (store / "trust.json").read_text() == before
    out = init_keystore(store, [1, 2], overwrite=True)
    assert (store / "trust.json").read_text() != before  # fresh keys
    assert [p.name for p in out.removed] == ["uas_5.pem"]
    assert not private_key_path(store, 5).exists()


def test_a_directory_holding_other_files_is_refused_even_with_overwrite(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(KeystoreError, match=r"is not empty and not a keystore .*notes\.txt"):
        init_keystore(tmp_path, [1], overwrite=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


@pytest.mark.parametrize("ids", [[], [0], [1, 1], [2**32], [True]])
def test_init_refuses_bad_ids(tmp_path, ids):
    with pytest.raises(KeystoreError, match="uas_ids"):
        init_keystore(tmp_path / "k", ids)
    assert not (tmp_path / "k").exists()


def test_a_private_key_others_can_read_is_refused_like_ssh_does(store):
    path = private_key_path(store, 1)
    os.chmod(path, 0o644)
    with pytest.raises(KeystoreError, match=r"uas_1\.pem' has mode 0644.*chmod 600"):
        load_keystore(store, 1)
    assert load_keystore(store, 2).uas_id == 2  # the others' keys are unaffected
    assert load_keystore(store).uas_id is None  # the lists alone need no private key


@pytest.mark.parametrize("name", [".", "trust.json", "revoked.json"])
def test_a_directory_or_list_others_can_write_is_refused(store, name):
    os.chmod(store / name, 0o777 if name == "." else 0o666)
    with pytest.raises(KeystoreError, match="group or others can write it"):
        load_trust(store)


@pytest.mark.parametrize(
    ("file", "content", "words"),
    [
        ("trust.json", "{", r"trust\.json' is not JSON"),
        ("trust.json", "{}", r"trust\.json' must be an object of UAS id -> public key"),
        ("trust.json", '{"x": "' + "ab" * 32 + '"}', "key 'x' is not a UAS id"),
        ("trust.json", '{"1": "zz"}', r"field '1' must be a public key of 64 .*got 'zz'"),
        ("trust.json", '{"1": "' + "ab" * 32 + '", "2": "' + "ab" * 32 + '"}', "share one key"),
        ("trust.json", '{"1": "' + "ab" * 32 + '", "01": "' + "cd" * 32 + '"}', "listed twice"),
        ("revoked.json", "[]", r"revoked\.json' must be an object with exactly the fields"),
        ("revoked.json", '{"uas_ids": 3, "public_keys": []}', "field 'uas_ids' must be a list"),
        ("revoked.json", '{"uas_ids": [-1], "public_keys": []}', "entry of 'uas_ids' -1 is not"),
        ("revoked.json", '{"uas_ids": [], "public_keys": ["00"]}', "entry of 'public_keys'"),
    ],
)
def test_a_bad_list_is_named_with_its_file_and_field(store, file, content, words):
    (store / file).write_text(content)
    with pytest.raises(KeystoreError, match=words):
        load_trust(store)


def test_a_missing_revocation_list_is_an_error_not_an_empty_one(store):
    (store / "revoked.json").unlink()
    with pytest.raises(KeystoreError, match=r"revoked\.json' is missing"):
        load_trust(store)


def test_a_key_that_does_not_match_the_trust_list_is_refused(store):
    private_key_path(store, 2).write_bytes(private_key_path(store, 1).read_bytes())
    with pytest.raises(KeystoreError, match=r"uas_2\.pem' does not match field '2' of .*trust"):
        load_keystore(store, 2)
    with pytest.raises(KeystoreError, match=r"has no key for UAS 3 \(it holds \[1, 2, 5\]\)"):
        load_keystore(store, 3)


def test_raw_keys_load_and_garbage_is_named(store):
    raw = Ed25519PrivateKey.generate()
    trust = json.loads((store / "trust.json").read_text())
    trust["1"] = raw.public_key().public_bytes_raw().hex()
    (store / "trust.json").write_text(json.dumps(trust))
    private_key_path(store, 1).write_bytes(raw.private_bytes_raw())
    assert load_keystore(store, 1).private_key.private_bytes_raw() == raw.private_bytes_raw()
    private_key_path(store, 1).write_bytes(b"not a key")
    with pytest.raises(KeystoreError, match="neither unencrypted PEM nor 32 raw bytes"):
        load_keystore(store, 1)


def test_revoke_adds_the_id_and_its_key(store):
    key2 = load_keystore(store, 2).trust.public_keys[2]
    revoke(store, [2])
    revoke(store, [2])  # twice is once
    trust = load_trust(store)
    assert trust.revoked_ids == {2} and trust.revoked_keys == {key2}
    assert _mode(store / "revoked.json") == 0o644
    with pytest.raises(KeystoreError, match=r"has no key for UAS \[9\]"):
        revoke(store, [9])
