"""What signing costs a message: sign and verify time (µs, p50 / p99) and bytes added.

For each payload size of ``--payload-bytes`` (default 504, a look-ahead's 21 steps x 3
float64 positions, and 1064, a plan look-ahead as the ``LookAhead`` message carries it)
this times, one call at a time over ``--reps`` calls in each of ``--rounds`` rounds (the
sizes take turns within a round):

* ``ed25519_sign`` / ``ed25519_verify``: the ``cryptography`` package's Ed25519 alone, over
  the bytes an envelope signs;
* ``sign``: :meth:`l2f_core.trust.Signer.sign` (header, sequence, signature);
* ``verify_accepted``: :meth:`l2f_core.trust.Verifier.verify` of a genuine envelope (parse,
  every check, the signature, the state update);
* ``verify_bad_signature``: the same for an envelope with a flipped payload bit;
* ``reject_rate_limited`` / ``reject_replay``: the rejections decided before any signature
  (what a flood or a replayed stream costs a receiver per message).

p50 and p99 are over every call of every round, in wall time (``perf_counter``);
``cpu_mean`` is the calling thread's CPU time per call (``thread_time`` over each loop),
which leaves out the time other processes held the core; ``p50_round_median`` is the median
of the rounds' p50s (its spread, ``p50_round_range``, says how steady the machine was). The
JSON also holds the load average before and after. Bytes added
per message are :data:`l2f_core.trust.OVERHEAD_BYTES`, also as a share of the payload.

Usage::

    python benchmarks/bench_signing.py [--payload-bytes 504,1064] [--reps 1000]
        [--rounds 10] [--out runs/bench/bench_signing.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "ros2_ws" / "src" / "l2f_core"))

import cryptography  # noqa: E402
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey  # noqa: E402

from l2f_core.trust import (  # noqa: E402
    OVERHEAD_BYTES,
    MessageKind,
    Signer,
    Status,
    TrustList,
    TrustParams,
    Verifier,
)

NOW = 1000.0
UNLIMITED = TrustParams(rate_hz=1e12, burst=2**62)
"""Limits no benchmark loop reaches, so that each call takes the path it is there for."""


def _time_each(fn, args) -> np.ndarray:
    """Wall seconds of each ``fn(a)``, one call at a time, then the CPU seconds of all.

    The last element is the calling thread's CPU time over the whole loop: a CPU clock
    read around each call would cost more than the shortest calls.
    """
    out = np.empty(len(args) + 1)
    clock = time.perf_counter
    cpu = time.thread_time()
    for i, a in enumerate(args):
        t = clock()
        fn(a)
        out[i] = clock() - t
    out[-1] = time.thread_time() - cpu
    return out


def _stats(rounds: list[np.ndarray]) -> dict:
    us = np.concatenate([r[:-1] for r in rounds]) * 1e6
    p50s = [float(np.median(r[:-1]) * 1e6) for r in rounds]
    return {
        "n": int(us.size),
        "p50_us": float(np.median(us)),
        "p99_us": float(np.percentile(us, 99)),
        "mean_us": float(us.mean()),
        "p50_round_median_us": float(np.median(p50s)),
        "p50_round_range_us": [min(p50s), max(p50s)],
        # the thread's CPU time per call: the cost without the time other processes held
        # the core, which makes most of a shared machine's wall p99
        "cpu_mean_us": float(sum(r[-1] for r in rounds) / us.size * 1e6),
    }


def _expect(verifier: Verifier, data: bytes, status: Status) -> None:
    got = verifier.verify(data, NOW).status
    if got is not status:
        raise RuntimeError(f"benchmark set-up: expected {status.value}, got {got.value}")


def _round(n_payload: int, reps: int, key, trust: TrustList) -> dict[str, np.ndarray]:
    payload = bytes(np.random.default_rng(n_payload).integers(0, 256, n_payload, np.uint8))
    signer = Signer(key, uas_id=1, epoch=7)
    out = {}
    signed = [signer.sign(MessageKind.LOOKAHEAD, payload, NOW)[:-64] for _ in range(8)]
    out["ed25519_sign"] = _time_each(key.sign, [signed[i % 8] for i in range(reps)])
    pub = key.public_key()
    pairs = [(s, key.sign(s)) for s in signed]
    out["ed25519_verify"] = _time_each(lambda p: pub.verify(p[1], p[0]),
                                       [pairs[i % 8] for i in range(reps)])  # fmt: skip
    out["sign"] = _time_each(
        lambda _: signer.sign(MessageKind.LOOKAHEAD, payload, NOW), range(reps)
    )
    fresh = Signer(key, uas_id=1, epoch=8)
    genuine = [fresh.sign(MessageKind.LOOKAHEAD, payload, NOW) for _ in range(reps)]
    v = Verifier(trust, UNLIMITED)
    out["verify_accepted"] = _time_each(lambda d: v.verify(d, NOW), genuine)
    if v.counts[Status.ACCEPTED] != reps:
        raise RuntimeError(f"benchmark set-up: {v.counts_by_name()} instead of {reps} accepted")
    bad = [bytearray(m) for m in (fresh.sign(MessageKind.LOOKAHEAD, payload, NOW)
                                  for _ in range(reps))]  # fmt: skip
    for m in bad:
        m[40] ^= 1
    bad = [bytes(m) for m in bad]
    _expect(Verifier(trust, UNLIMITED), bad[0], Status.BAD_SIGNATURE)
    out["verify_bad_signature"] = _time_each(lambda d: v.verify(d, NOW), bad)
    # replays of messages the verifier has accepted: rejected before the signature
    out["reject_replay"] = _time_each(lambda d: v.verify(d, NOW), genuine)
    flood = Verifier(trust, TrustParams(rate_hz=1e-9, burst=1))
    _expect(flood, genuine[0], Status.ACCEPTED)
    _expect(flood, genuine[1], Status.RATE_LIMITED)
    out["reject_rate_limited"] = _time_each(lambda d: flood.verify(d, NOW), genuine)
    return out


def bench(sizes: list[int], reps: int, rounds: int) -> list[dict]:
    """One row per payload size; the sizes take turns within each round.

    A slow spell of a shared machine then falls on every size alike.
    """
    key = Ed25519PrivateKey.generate()
    trust = TrustList({1: key.public_key().public_bytes_raw(), 2: bytes(32)})
    per_size = {n: [] for n in sizes}
    for _ in range(rounds):
        for n in sizes:
            per_size[n].append(_round(n, reps, key, trust))
    return [
        {
            "payload_bytes": n,
            "bytes_added": OVERHEAD_BYTES,
            "bytes_added_share": OVERHEAD_BYTES / n,
            **{name: _stats([r[name] for r in runs]) for name in runs[0]},
        }
        for n, runs in per_size.items()
    ]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--payload-bytes", default="504,1064")
    ap.add_argument("--reps", type=int, default=1000)
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--out", default="runs/bench/bench_signing.json")
    args = ap.parse_args(argv)
    try:
        sizes = [int(s) for s in args.payload_bytes.split(",") if s.strip()]
    except ValueError:
        ap.error(f"--payload-bytes must be sizes in bytes, got {args.payload_bytes!r}")
    if not sizes or min(sizes) < 1:
        ap.error(f"--payload-bytes must be sizes >= 1, got {args.payload_bytes!r}")
    if args.reps < 100:
        ap.error(f"--reps must be >= 100 (a p99 needs them), got {args.reps}")
    if args.rounds < 1:
        ap.error(f"--rounds must be >= 1, got {args.rounds}")
    load_before = os.getloadavg()
    rows = bench(sizes, args.reps, args.rounds)
    load_after = os.getloadavg()
    names = [k for k, v in rows[0].items() if isinstance(v, dict)]
    print(f"{'payload':>8} {'added':>11} " + " ".join(f"{n:>22}" for n in names))
    print(f"{'':>8} {'':>11} " + " ".join(f"{'p50 / p99 / cpu us':>22}" for _ in names))
    for r in rows:
        added = f"{r['bytes_added']} ({r['bytes_added_share']:.0%})"
        cells = " ".join(
            f"{r[n]['p50_us']:>6.1f} /{r[n]['p99_us']:>7.1f} /{r[n]['cpu_mean_us']:>6.1f}"
            for n in names
        )
        print(f"{r['payload_bytes']:>8} {added:>11} {cells}")
    print(f"load average (1 min) {load_before[0]:.2f} before, {load_after[0]:.2f} after")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    res = {
        "machine": platform.platform(),
        "processor": platform.processor(),
        "cryptography": cryptography.__version__,
        "reps": args.reps,
        "rounds": args.rounds,
        "load_average_1min": [load_before[0], load_after[0]],
        "rows": rows,
    }
    out.write_text(json.dumps(res, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
