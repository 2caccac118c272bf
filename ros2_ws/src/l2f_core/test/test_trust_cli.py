"""``./l2f keys`` as a user meets it: init, revoke, ranges, refusals."""

from __future__ import annotations

import os
import stat
import subprocess
from pathlib import Path

import pytest

from l2f_core.trust.keys_cli import parse_uas_ids
from l2f_core.trust.keystore import load_keystore, load_trust

ROOT = Path(__file__).resolve().parents[4]


def _keys(*args):
    return subprocess.run(
        [str(ROOT / "l2f"), "keys", *map(str, args)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_init_writes_a_keystore_and_says_what_it_wrote(tmp_path):
    d = tmp_path / "fleet"
    out = _keys("init", d, "--uas", "1..4")
    assert out.returncode == 0, out.stderr
    assert f"wrote a keystore of 4 UAS to {d}" in out.stdout
    for name in ("uas_1.pem (0600, private)", "uas_4.pem", "trust.json", "revoked.json"):
        assert name in out.stdout
    assert stat.S_IMODE(os.stat(d).st_mode) == 0o700
    assert sorted(load_trust(d).public_keys) == [1, 2, 3, 4]
    assert load_keystore(d, 3).uas_id == 3


def test_init_refuses_an_existing_keystore_unless_forced(tmp_path):
    d = tmp_path / "fleet"
    assert _keys("init", d, "--uas", "1,2,5").returncode == 0
    before = (d / "trust.json").read_text()
    again = _keys("init", d, "--uas", "1,2,5")
    assert again.returncode == 2 and "refusing to overwrite" in again.stderr
    assert (d / "trust.json").read_text() == before
    forced = _keys("init", d, "--uas", "1..2", "--force")
    assert forced.returncode == 0, forced.stderr
    assert "removed uas_5.pem" in forced.stdout
    assert sorted(load_trust(d).public_keys) == [1, 2]


def test_revoke_lists_the_uas_and_refuses_an_unknown_one(tmp_path):
    d = tmp_path / "fleet"
    assert _keys("init", d, "--uas", "1..3").returncode == 0
    out = _keys("revoke", d, "--uas", "2")
    assert out.returncode == 0, out.stderr
    assert "revoked UAS [2]" in out.stdout and load_trust(d).revoked_ids == {2}
    bad = _keys("revoke", d, "--uas", "7")
    assert bad.returncode == 2 and "has no key for UAS [7]" in bad.stderr


@pytest.mark.parametrize(
    ("spec", "words"),
    [
        ("4..1", "range '4..1' is empty"),
        ("0..3", "'0..3' leaves [1, 4294967295]"),
        ("1..x", "'1..x' is neither a UAS id nor a range"),
        ("1,,2", "'' is neither a UAS id nor a range"),
        ("1..3,2", "UAS ids [2] appear more than once"),
    ],
)
def test_bad_ranges_are_errors_naming_them(tmp_path, spec, words):
    out = _keys("init", tmp_path / "fleet", "--uas", spec)
    assert out.returncode == 2
    assert words in out.stderr
    assert not (tmp_path / "fleet").exists()


def test_help_lists_keys():
    out = subprocess.run(
        [str(ROOT / "l2f"), "--help"], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0 and "keys" in out.stdout


@pytest.mark.parametrize(
    ("spec", "ids"),
    [("1..4", (1, 2, 3, 4)), ("1,2,5", (1, 2, 5)), ("7", (7,)), ("5, 1..2", (1, 2, 5))],
)
def test_ranges_and_lists_parse(spec, ids):
    assert parse_uas_ids(spec) == ids
