"""``./l2f fleet SCENARIO``: fly a fleet in lockstep with one or several methods.

SCENARIO is a plan file (``.npz``, the plan-file contract; an optional scalar ``delta``
gives the minimum separation, default 0.1 m) or a generator with parameters
(``circle_swap:n=32,radius=3``; see :mod:`l2f_sim.lockstep.generators`). Writes DIR
(``--out``, default ``runs/fleet-<UTC time>``): ``fleet.json`` and ``flown_seed<k>.npz``
per ``shared/spec/fleet-runs.md``; with several ``--method`` s one sub-directory per
method, ``comparison.json``, ``comparison.png`` and a printed table. Prints DIR on its
last line; exit 0 when the runs completed (whatever their outcome), 2 on bad input,
with a message naming the field, before anything is written. A run whose flown file and
result exist is not flown again. The command is a thin layer over
:func:`l2f_sim.lockstep.api.fly_fleet`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from l2f_sim.lockstep.api import fly_fleet
from l2f_sim.lockstep.campaign import write_json
from l2f_sim.lockstep.comparison import comparison_row, figure, table
from l2f_sim.lockstep.registry import DEFAULT_METHOD, method_names


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="l2f fleet",
        description="Fly a fleet in process, in lockstep, with one or several methods.",
    )
    p.add_argument("scenario", help="plan file (.npz) or generator spec NAME[:key=value,...]")
    p.add_argument(
        "--method",
        default=DEFAULT_METHOD,
        help=f"method, or several comma-separated (known: {', '.join(method_names())}; "
        f"default {DEFAULT_METHOD}, the CA-MPC node's)",
    )
    p.add_argument("--seeds", type=int, default=1, metavar="K", help="runs: seeds 0..K-1")
    p.add_argument("--delay-ms", type=float, default=0.0, metavar="D", help="link delay [ms]")
    p.add_argument("--loss", type=float, default=0.0, metavar="P", help="loss probability")
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help="output directory")
    p.add_argument("--workers", type=int, default=2, metavar="W", help="processes (default 2)")
    p.add_argument(
        "--physics",
        action="store_true",
        help="fly the PyBullet Crazyflies with their controller, not the double integrator",
    )
    return p


def compare(docs: dict[str, dict], out: Path) -> str:
    """comparison.json, comparison.png and the table of several methods' runs."""
    rows = [comparison_row(doc) for doc in docs.values()]
    write_json(out / "comparison.json", {"rows": rows})
    figure(rows, out / "comparison.png")
    return table(rows)


def main(argv: list[str] | None = None) -> int:
    """Run ``l2f fleet``; returns the exit status (see the module docstring)."""
    args = _parser().parse_args(argv)
    try:
        results = fly_fleet(
            args.scenario,
            methods=str(args.method).split(","),
            seeds=args.seeds,
            delay_ms=args.delay_ms,
            loss=args.loss,
            physics=args.physics,
            out=args.out,
            workers=args.workers,
        )
    except ValueError as exc:
        print(f"l2f fleet: error: {exc}", file=sys.stderr)
        return 2
    for m, r in results.items():
        print(
            f"{m}: {len(r.runs)} runs, {r.separated} separated, {r.all_reached} with "
            f"every goal reached, {r.deadlocks} deadlocked"
        )
    out = next(iter(results.values())).out
    if len(results) > 1:
        out = out.parent
        print(compare({m: r.to_dict() for m, r in results.items()}, out))
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
