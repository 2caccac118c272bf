"""Benchmark of fleet-scale deconfliction: methods x scenario families x N x seeds, lockstep.

Every cell (family, N, method) is ``--seeds`` runs of ``./l2f fleet``'s campaign code
(:func:`l2f_sim.lockstep.campaign.fleet_campaign`): the family's generator at N UAS with
its default parameters, the run's seed drawing the generator's jitter and the link's
losses, vehicles with the paper's limits tracking each method's setpoints at 50 Hz
(``--physics``: the PyBullet Crazyflies at 60 Hz).
Runs are independent jobs on a local process pool (``--workers``) and resumable: the
cells' run directories under ``--runs`` keep every flown file and result, so a campaign
stopped half-way goes on where it stopped. Writes the comparison rows and the table to
``--out`` (JSON) and the comparison figure (separation kept, tubes kept, completion, CPU
per UAS, each against N per method) beside it.

Usage::

    python benchmarks/bench_fleet.py [--families circle_swap,crossings] [--sizes 8,16]
        [--methods none,pairwise,paper,orca] [--seeds 3] [--delay-ms 0] [--loss 0]
        [--workers 2] [--physics] [--out runs/bench/bench_fleet.json] [--runs runs/bench/fleet]
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("l2f_core", "l2f_deconflict", "l2f_planner", "l2f_sim"):
    sys.path.insert(0, str(ROOT / "ros2_ws" / "src" / pkg))

from l2f_sim.lockstep.campaign import fleet_campaign, write_json  # noqa: E402
from l2f_sim.lockstep.comparison import comparison_row, figure, table  # noqa: E402
from l2f_sim.lockstep.generators import GENERATORS, parse_generator  # noqa: E402
from l2f_sim.lockstep.registry import method_names  # noqa: E402


def _names(text: str, known, what: str) -> list[str]:
    names = [x.strip() for x in text.split(",") if x.strip()]
    for x in names:
        if x not in known:
            raise SystemExit(f"--{what}: unknown {x!r} (known: {', '.join(known)})")
    return names


def main(argv=None) -> int:
    """Run the campaign; print the table; write JSON and the figure."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", default="circle_swap,crossings")
    ap.add_argument("--sizes", default="8,16")
    ap.add_argument("--methods", default="none,pairwise,paper,orca")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--delay-ms", type=float, default=0.0)
    ap.add_argument("--loss", type=float, default=0.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--physics", action="store_true", help="PyBullet Crazyflies")
    ap.add_argument("--out", type=Path, default=ROOT / "runs/bench/bench_fleet.json")
    ap.add_argument("--runs", type=Path, default=ROOT / "runs/bench/fleet")
    args = ap.parse_args(argv)
    families = _names(args.families, sorted(GENERATORS), "families")
    methods = _names(args.methods, method_names(), "methods")
    sizes = [int(x) for x in args.sizes.split(",") if x.strip()]
    rows = []
    cpu0, wall0 = time.process_time(), time.perf_counter()
    for family in families:
        for n in sizes:
            spec = parse_generator(f"{family}:n={n}")
            cell = args.runs / f"{family}_n{n}"
            if args.delay_ms or args.loss:
                cell = cell.with_name(f"{cell.name}_d{args.delay_ms:g}_l{args.loss:g}")
            if args.physics:
                cell = cell.with_name(f"{cell.name}_physics")
            docs = fleet_campaign(
                spec.text,
                methods,
                args.seeds,
                args.delay_ms,
                args.loss,
                cell,
                args.workers,
                physics=args.physics,
            )
            rows += [comparison_row(docs[m], family) for m in methods]
            print(f"{family} N={n}: done", flush=True)
    text = table(rows)
    print(text)
    write_json(
        args.out,
        {
            "benchmark": "bench_fleet",
            "command": "python benchmarks/bench_fleet.py " + " ".join(argv or sys.argv[1:]),
            "families": families,
            "sizes": sizes,
            "methods": methods,
            "seeds": args.seeds,
            "delay_ms": args.delay_ms,
            "loss": args.loss,
            "vehicles": "physics" if args.physics else "model",
            "machine": {"python": platform.python_version(), "cpu": platform.processor()},
            "campaign_wall_s": round(time.perf_counter() - wall0, 1),
            "main_process_cpu_s": round(time.process_time() - cpu0, 1),
            "rows": rows,
            "table": text,
        },
    )
    print(figure(rows, args.out.with_suffix(".png")))
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
