"""Command line of the fleet keystore (``./l2f keys``).

./l2f keys init DIR --uas 1..4          # keys of UAS 1-4, their trust list, no revocations
./l2f keys init DIR --uas 1,2,5 --force # replace the keystore in DIR
./l2f keys revoke DIR --uas 3           # put UAS 3 and its key on the revocation list
"""

from __future__ import annotations

import argparse
import sys

from l2f_core.trust.envelope import U32_MAX
from l2f_core.trust.keystore import (
    REVOKED_FILE,
    KeystoreError,
    check_uas_ids,
    init_keystore,
    revoke,
)


def parse_uas_ids(text: str) -> tuple[int, ...]:
    """``"1..4"``, ``"1,2,5"`` or both (``"1..3,7"``) as sorted ids, or ``ValueError``."""
    ids: list[int] = []
    for part in text.split(","):
        part = part.strip()
        lo, sep, hi = part.partition("..")
        bounds = (lo, hi) if sep else (lo,)
        if not all(b.strip().isdigit() and b.strip().isascii() for b in bounds):
            raise ValueError(
                f"--uas: {part!r} is neither a UAS id nor a range A..B (give e.g. 1..4 or 1,2,5)"
            )
        a, b = int(lo), int(hi) if sep else int(lo)
        if a < 1 or b > U32_MAX:
            raise ValueError(f"--uas: {part!r} leaves [1, {U32_MAX}], the UAS ids")
        if b < a:
            raise ValueError(f"--uas: range {part!r} is empty (its end is below its start)")
        if b - a >= 100_000:
            raise ValueError(f"--uas: range {part!r} names {b - a + 1} UAS, more than 100000")
        ids.extend(range(a, b + 1))
    return check_uas_ids(ids, "--uas")


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of ``./l2f keys``."""
    parser = argparse.ArgumentParser(
        prog="l2f keys",
        description="The fleet keystore of signed protocol traffic (docs/trust.md).",
    )
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    init = sub.add_parser("init", help="write a keystore: one Ed25519 key per UAS")
    init.add_argument("directory", metavar="DIR", help="keystore directory (created, 0700)")
    init.add_argument("--uas", required=True, help="UAS ids: 1..N, 1,2,5 or 1..3,7")
    init.add_argument(
        "--force", action="store_true", help="replace a keystore that DIR already holds"
    )
    rev = sub.add_parser("revoke", help="add UAS and their keys to the revocation list")
    rev.add_argument("directory", metavar="DIR", help="keystore directory")
    rev.add_argument("--uas", required=True, help="UAS ids: K, 1,2,5 or 1..3")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command; returns the exit status (0 on success)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits on bad usage; report it as a status
        return int(exc.code or 0)
    try:
        ids = parse_uas_ids(args.uas)
        if args.action == "init":
            out = init_keystore(args.directory, ids, overwrite=args.force)
        else:
            out = revoke(args.directory, ids)
    except (KeystoreError, ValueError, OSError) as exc:
        print(f"l2f keys {args.action}: error: {exc}", file=sys.stderr)
        return 2
    if args.action == "init":
        print(f"wrote a keystore of {len(out.uas_ids)} UAS to {out.directory} (mode 0700):")
        for path in out.written:
            mode = "0600, private" if path.suffix == ".pem" else "0644"
            print(f"  {path.name} ({mode})")
        for path in out.removed:
            print(f"  removed {path.name} (a UAS not in --uas)")
    else:
        print(f"revoked UAS {list(out.uas_ids)} and their keys in {out.directory / REVOKED_FILE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
