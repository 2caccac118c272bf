"""Benchmark of a lower-priority UAS that detects its conflict late, and the high acting alone.

It flies the shipped ``headon_short_range`` scenario closed loop (real DDS, PyBullet, real
time): the head-on of ``headon_2uas`` with UAS 1, the pair's low, checking for conflicts
only with peers within ``range`` of it (its own ``comm_range``), and UAS 2 resolving alone
a conflict left unanswered for ``after`` seconds (``high_acts_after_s``; 0: never, the
paper's protocol). For each range, ``after`` and repeat it reports the flown minimum
separation (inf-norm, bag odometry) against δ, collisions, and who resolved the conflict:
``alone`` the high's ``unanswered_conflict`` events, ``res`` ``resolved`` events, ``rt``
proposals sent (exchanges that waited for the high), ``fail`` ``resolution_failed``.

Usage::

    python benchmarks/bench_short_range.py [--ranges 0.3 0.5 1 1.5 2 10] [--after 0 0.5]
        [--repeats 1] [--out runs/bench/short_range.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

EVENTS = ("unanswered_conflict", "resolved", "proposal_sent", "resolution_failed")


def _one(comm_range: float, after: float, work: Path) -> dict:
    out = work / f"r{comm_range}-a{after}-{time.monotonic_ns()}"
    argv = [sys.executable, "-m", "l2f_sim.sim_cli", "headon_short_range", "--no-viz"]
    argv += ["--set", f"range={comm_range}", "--set", f"after={after}", "--out", str(out)]
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    t0 = time.monotonic()
    done = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=300)
    row = {"comm_range_m": comm_range, "high_acts_after_s": after}
    row["wall_s"] = time.monotonic() - t0
    report_path = out / "report.json"
    if done.returncode != 0 or not report_path.is_file():
        row["error"] = (done.stdout + done.stderr)[-500:]
        return row
    report = json.loads(report_path.read_text())
    m = report["metrics"]
    row["delta"] = report["delta_m"]
    row["min_separation_m"] = m["min_separation_m"]
    row["delta_kept"] = m["min_separation_m"] >= report["delta_m"]
    row["collisions"] = len(m["collisions"])
    row["events"] = {k: int(m["event_counts"].get(k, 0)) for k in EVENTS}
    return row


def _table(rows: list[dict]) -> str:
    head = (
        f"{'range m':>8s} {'after s':>8s} {'sep m':>7s} {'coll':>5s} {'alone':>6s} "
        f"{'res':>4s} {'rt':>3s} {'fail':>5s}"
    )
    lines = [head]
    for r in rows:
        if "error" in r:
            lines.append(f"{r['comm_range_m']:8.2f} {r['high_acts_after_s']:8.2f}  error")
            continue
        e = r["events"]
        lines.append(
            f"{r['comm_range_m']:8.2f} {r['high_acts_after_s']:8.2f} "
            f"{r['min_separation_m']:7.3f} {r['collisions']:5d} "
            f"{e['unanswered_conflict']:6d} {e['resolved']:4d} {e['proposal_sent']:3d} "
            f"{e['resolution_failed']:5d}"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ranges", nargs="+", type=float, default=[0.3, 0.5, 1.0, 1.5, 2.0, 10.0])
    ap.add_argument("--after", nargs="+", type=float, default=[0.0, 0.5])
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--out", default="runs/bench/short_range.json")
    args = ap.parse_args(argv)
    bad = [v for v in args.ranges if not v > 0.0] + [v for v in args.after if not v >= 0.0]
    if bad or args.repeats < 1:
        ap.error("--ranges must be > 0, --after >= 0 and --repeats >= 1")
    rows = []
    with tempfile.TemporaryDirectory(prefix="l2f_short_range_") as tmp:
        for comm_range in args.ranges:
            for after in args.after:
                for _ in range(args.repeats):
                    rows.append(_one(comm_range, after, Path(tmp)))
                    print(_table(rows[-1:]).splitlines()[-1], flush=True)
    print(_table(rows))
    result = {
        "benchmark": "short_range",
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
        "argv": sys.argv[1:],
        "runs": rows,
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
