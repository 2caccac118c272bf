"""``./l2f fleet SCENARIO``: fly a fleet in lockstep with one or several methods.

SCENARIO is a plan file (``.npz``, the plan-file contract; an optional scalar ``delta``
gives the minimum separation, default 0.1 m) or a generator with parameters
(``circle_swap:n=32,radius=3``; see :mod:`l2f_sim.lockstep.generators`). Writes DIR
(``--out``, default ``runs/fleet-<UTC time>``): ``fleet.json`` and ``flown_seed<k>.npz``
per ``shared/spec/fleet-runs.md``; with several ``--method`` s one sub-directory per
method, ``comparison.json``, ``comparison.png`` and a printed table. Prints DIR on its
last line; exit 0 when the runs completed (whatever their outcome), 2 on bad input,
with a message naming the field, before anything is written. A run whose flown file and
result exist is not flown again.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from l2f_sim.lockstep.campaign import fleet_campaign, scenario_plans, write_json
from l2f_sim.lockstep.comparison import comparison_row, figure, table
from l2f_sim.lockstep.registry import DEFAULT_METHOD, method_names


def default_out() -> Path:
    """``runs/fleet-<UTC time>`` under ``$L2F_ROOT`` (else the working directory)."""
    root = Path(os.environ.get("L2F_ROOT", Path.cwd()))
    return root / "runs" / time.strftime("fleet-%Y%m%d-%H%M%S", time.gmtime())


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


def check_arguments(args: argparse.Namespace) -> list[str]:
    """The methods, after every argument is checked (``ValueError`` naming the field)."""
    methods = [m.strip() for m in str(args.method).split(",") if m.strip()]
    if not methods:
        raise ValueError("--method: name at least one method")
    known = method_names()
    for m in methods:
        if m not in known:
            raise ValueError(f"--method: unknown method {m!r} (known: {', '.join(known)})")
    if len(set(methods)) != len(methods):
        raise ValueError(f"--method: a method is named twice in {args.method!r}")
    if args.seeds < 1:
        raise ValueError(f"--seeds: must be >= 1, got {args.seeds}")
    if not (np.isfinite(args.delay_ms) and args.delay_ms >= 0):
        raise ValueError(f"--delay-ms: must be finite and >= 0, got {args.delay_ms}")
    if not (np.isfinite(args.loss) and 0.0 <= args.loss < 1.0):
        raise ValueError(f"--loss: must be in [0, 1), got {args.loss}")
    if args.workers < 1:
        raise ValueError(f"--workers: must be >= 1, got {args.workers}")
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        raise ValueError(f"--out: {str(args.out)!r} exists and is not a directory")
    scenario_plans(args.scenario, 0)  # the plan file or the generator, checked
    return methods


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
        methods = check_arguments(args)
    except ValueError as exc:
        print(f"l2f fleet: error: {exc}", file=sys.stderr)
        return 2
    out = args.out or default_out()
    docs = fleet_campaign(
        args.scenario,
        methods,
        args.seeds,
        args.delay_ms,
        args.loss,
        out,
        args.workers,
        physics=args.physics,
    )
    for m, doc in docs.items():
        s = doc["summary"]
        print(
            f"{m}: {s['runs']} runs, {s['separated']} separated, {s['all_reached']} with "
            f"every goal reached, {s['deadlocks']} deadlocked"
        )
    if len(methods) > 1:
        print(compare(docs, out))
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
