"""Command line of the conflict generator (``./l2f scenarios``).

python -m l2f_deconflict.scenarios_cli --family paper --count 2000 --seed 0 --out s.npz
python -m l2f_deconflict.scenarios_cli --list
"""

from __future__ import annotations

import argparse
import sys

from l2f_deconflict.scenario_io import save_scenarios
from l2f_deconflict.scenarios import FAMILIES, generate


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of ``./l2f scenarios``."""
    parser = argparse.ArgumentParser(
        prog="l2f scenarios",
        description="Generate a set of conflicting two-UAS look-aheads in the shared "
        "scenario format (docs/file-formats.md).",
    )
    parser.add_argument(
        "--family",
        choices=sorted(FAMILIES),
        default="paper",
        help="scenario family (default: paper)",
    )
    parser.add_argument("--count", type=int, default=2000, help="number of cases M")
    parser.add_argument("--seed", type=int, default=0, help="RNG seed (>= 0)")
    parser.add_argument("--out", help="output .npz file")
    parser.add_argument("--list", action="store_true", help="list the families and exit")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command; returns the exit status (0 on success)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits on bad usage; report it as a status
        return int(exc.code or 0)
    if args.list:
        for name, cfg in FAMILIES.items():
            print(f"{name:16s} {cfg.description}")
        return 0
    if not args.out:
        print("l2f scenarios: error: --out is required", file=sys.stderr)
        return 2
    try:
        sset = generate(args.family, args.count, args.seed)
        path = save_scenarios(args.out, sset)
    except (ValueError, OSError) as exc:
        print(f"l2f scenarios: error: {exc}", file=sys.stderr)
        return 2
    rate = float(sset.extras["acceptance_rate"])
    print(
        f"wrote {sset.n_cases} {args.family} conflicts (seed {args.seed}, N = "
        f"{sset.n_steps}, acceptance {rate:.1%}) to {path}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
