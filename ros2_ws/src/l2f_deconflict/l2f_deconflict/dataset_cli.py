r"""Command line of the CR-S dataset build (``./l2f dataset``).

    python -m l2f_deconflict.dataset_cli --family paper --train 14000 --test 10000 \
        --seed 0 --out runs/dataset/paper --workers 2

Resumable: rerun the same command after an interruption and it continues at the first
missing shard (the folder's ``manifest.json`` must match the arguments). Prints the
measured labelling rate and writes it, with the MILP status counts, to
``OUT/build-<time>.json``. Exit status 0 on success, 2 on bad usage.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of ``./l2f dataset``."""
    p = argparse.ArgumentParser(
        prog="l2f dataset",
        description="Generate conflicting pairs and label them with the centralised MILP "
        "(training and test sets of the learned conflict resolution).",
    )
    p.add_argument(
        "--family", default="paper", help="scenario family, or a comma-separated list (paper)"
    )
    p.add_argument("--train", type=int, default=14000, help="training pairs (14000)")
    p.add_argument("--test", type=int, default=10000, help="test pairs (10000)")
    p.add_argument("--seed", type=int, default=0, help="base seed (0)")
    p.add_argument("--out", required=True, help="output folder (resumed if it exists)")
    p.add_argument("--workers", type=int, default=2, help="labelling processes (2)")
    p.add_argument("--shard-size", type=int, default=500, help="pairs per shard file (500)")
    p.add_argument("--rho", type=float, default=0.055, help="tube radius [m] (0.055)")
    p.add_argument("--time-limit", type=float, default=10.0, help="MILP time limit [s] (10)")
    p.add_argument(
        "--objective",
        default="input_l1",
        choices=("input_l1", "feasibility"),
        help="MILP objective (input_l1: deterministic minimal manoeuvre)",
    )
    p.add_argument("--max-shards", type=int, default=None, help="stop after this many new shards")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the command; returns the exit status."""
    from l2f_deconflict.dataset import DatasetConfig, build_dataset

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    try:
        config = DatasetConfig(
            families=tuple(f for f in args.family.split(",") if f),
            n_train=args.train,
            n_test=args.test,
            seed=args.seed,
            shard_size=args.shard_size,
            rho=args.rho,
            milp_time_limit=args.time_limit,
            milp_objective=args.objective,
        )
        rep = build_dataset(
            args.out,
            config,
            workers=args.workers,
            progress=not args.no_progress,
            max_shards=args.max_shards,
        )
    except ValueError as exc:
        print(f"l2f dataset: error: {exc}", file=sys.stderr)
        return 2
    n_total = config.n_train + config.n_test
    eta_h = n_total / rep.samples_per_s / 3600.0 if rep.samples_per_s > 0 else float("nan")
    print(
        f"built {rep.shards_built} shard(s), kept {rep.shards_skipped}; "
        f"{rep.pairs_labelled} pairs in {rep.wall_s:.1f} s = {rep.samples_per_s:.2f} pairs/s "
        f"with {args.workers} worker(s); the whole {n_total}-pair set at this rate: "
        f"{eta_h:.2f} h"
    )
    print(f"MILP status counts: {rep.status_counts}; complete: {rep.complete}")
    record = {
        "argv": list(sys.argv[1:] if argv is None else argv),
        "config": config.to_dict(),
        "workers": args.workers,
        "shards_built": rep.shards_built,
        "shards_skipped": rep.shards_skipped,
        "pairs_labelled": rep.pairs_labelled,
        "wall_s": rep.wall_s,
        "samples_per_s": rep.samples_per_s,
        "extrapolated_full_set_h": eta_h,
        "status_counts": rep.status_counts,
        "complete": rep.complete,
    }
    out = Path(args.out) / f"build-{time.strftime('%Y%m%dT%H%M%S')}.json"
    out.write_text(json.dumps(record, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
