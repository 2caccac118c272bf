r"""Command line of the offline evaluation (``./l2f eval``).

    python -m l2f_deconflict.eval_cli --scenarios s.npz --policy greedy --out r.npz
    python -m l2f_deconflict.eval_cli --scenarios s.npz --policy greedy --rho-over-delta 0.5 \
        --limit 100 --seed 0 --out r.npz
    python -m l2f_deconflict.eval_cli --sweep --scenarios s.npz --policy random \
        --policy greedy --ratios 0.5,0.95,1.15 --out runs/table1
    python -m l2f_deconflict.eval_cli --scenarios s.npz --policy lstm \
        --model runs/crs/model/model.pt --out r.npz

``--model PATH`` picks the network of the ``lstm*`` pipelines (default: the shipped
model).

Exit status: 0 on success; 2 on bad usage or an unreadable / invalid scenario file (the
message names the key and the value, or the non-conflicting cases); 3 when the project's
``separated`` disagrees with the independent verifier on some case (the result file is
still written, the message lists the cases).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_DISAGREEMENT = 3


def _ratios(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"not a comma-separated list of numbers: {text!r}"
        ) from None
    if not values or any(not (v >= 0.0) or v == float("inf") for v in values):
        raise argparse.ArgumentTypeError(f"ratios must be finite numbers >= 0, got {text!r}")
    return values


def build_parser(policy_names: tuple[str, ...]) -> argparse.ArgumentParser:
    """Argument parser of ``./l2f eval``."""
    p = argparse.ArgumentParser(
        prog="l2f eval",
        description="Run a deconfliction pipeline on every case of a scenario file "
        "(docs/file-formats.md), write the result file, print a summary.",
    )
    p.add_argument("--scenarios", required=True, help="scenario file (.npz, shared format)")
    p.add_argument(
        "--policy",
        action="append",
        required=True,
        help=f"pipeline, one of: {', '.join(policy_names)}; repeat it (or give "
        "a comma-separated list) with --sweep",
    )
    p.add_argument(
        "--rho-over-delta",
        type=float,
        default=None,
        metavar="R",
        help="override both tube radii with R * delta",
    )
    p.add_argument("--limit", type=int, default=None, metavar="M", help="first M cases only")
    p.add_argument("--seed", type=int, default=None, help="seed of stochastic policies")
    p.add_argument("--u-max", type=float, default=5.9, help="input bound [m/s^2] (5.9)")
    p.add_argument("--v-max", type=float, default=2.0, help="velocity bound [m/s] (2.0)")
    p.add_argument(
        "--out", required=True, help="result file (.npz); with --sweep an output folder"
    )
    p.add_argument("--summary-json", default=None, help="also write the summary as JSON")
    p.add_argument(
        "--sweep",
        action="store_true",
        help="sweep policies x --ratios, write Table 1 (md + json) and the figure",
    )
    p.add_argument(
        "--ratios",
        type=_ratios,
        default=(0.5, 0.95, 1.15),
        help="rho/delta values of --sweep (default 0.5,0.95,1.15)",
    )
    p.add_argument(
        "--model",
        default=None,
        metavar="PATH",
        help="lstm pipelines: model file (default: the shipped one)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def _policies(raw: list[str], known: tuple[str, ...]) -> list[str]:
    out = []
    for item in raw:
        for name in item.split(","):
            if name and name not in known:
                raise ValueError(f"unknown policy {name!r}; known: {', '.join(known)}")
            if name and name not in out:
                out.append(name)
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the command; returns the exit status (see the module docstring)."""
    from l2f_deconflict.evaluate import evaluate, format_summary_table, plan_bounds, sweep
    from l2f_deconflict.registry import LEARNED_PIPELINES, pipeline_names
    from l2f_deconflict.scenario_io import load_scenarios, save_results

    known = pipeline_names()
    parser = build_parser(known)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)

    def fail(msg: str, code: int = EXIT_USAGE) -> int:
        print(f"l2f eval: error: {msg}", file=sys.stderr)
        return code

    try:
        policies = _policies(args.policy, known)
        if not args.sweep and len(policies) != 1:
            return fail(f"give exactly one --policy without --sweep, got {policies}")
        if args.sweep and args.rho_over_delta is not None:
            return fail("--rho-over-delta does not combine with --sweep (use --ratios)")
        model_path = None
        if args.model is not None:
            if not Path(args.model).is_file():
                return fail(f"--model {args.model}: no such file")
            if not any(name in LEARNED_PIPELINES for name in policies):
                return fail(f"--model is for the lstm pipelines; none of {policies} uses it")
            model_path = Path(args.model).resolve()
        scenarios = load_scenarios(args.scenarios)
    except ValueError as exc:
        return fail(str(exc))
    meta = {"scenarios": str(args.scenarios), "cases_in_file": scenarios.n_cases}
    bounds = plan_bounds(scenarios, args.u_max, args.v_max)
    meta["plans_beyond_bounds"] = bounds.n_cases
    valid = all(math.isfinite(b) and b > 0 for b in (args.u_max, args.v_max))  # else refused below
    if bounds.n_cases and valid:
        print(
            f"l2f eval: warning: the plans of {bounds.n_cases} of {scenarios.n_cases} cases "
            f"go beyond the enforced bounds (planned |v| up to {bounds.max_speed:.2f} m/s, "
            f"v_max {args.v_max:g}; |u| up to {bounds.max_accel:.2f} m/s^2, u_max "
            f"{args.u_max:g}): a UAS that keeps such a plan breaks them, and its case "
            "counts as not separated; --v-max / --u-max set other bounds",
            file=sys.stderr,
        )
    for key in ("family", "seed"):
        value = scenarios.extras.get(key)
        if value is not None and value.ndim == 0:
            meta[key] = value.item()
    try:
        if args.sweep:
            res = sweep(
                scenarios, policies, args.out, ratios=args.ratios, limit=args.limit,
                seed=args.seed, u_max=args.u_max, v_max=args.v_max,
                progress=not args.no_progress, meta=meta, model_path=model_path,
            )  # fmt: skip
            summaries = list(res.summaries)
            print(format_summary_table(summaries))
            for key in ("table_md", "table_json", "figure"):
                print(f"{key}: {res.files[key]}")
            n_dis = res.n_disagreements
        else:
            run = evaluate(
                scenarios, policies[0], rho_over_delta=args.rho_over_delta,
                limit=args.limit, seed=args.seed, u_max=args.u_max, v_max=args.v_max,
                progress=not args.no_progress, model_path=model_path,
            )  # fmt: skip
            path = save_results(args.out, run.results)
            summaries = [run.summary]
            print(format_summary_table(summaries))
            print(
                f"status: {dict(run.summary.status_counts)}; verifier: "
                f"{run.summary.n_borderline} borderline, {run.summary.n_disagreements} "
                "disagreement(s)"
            )
            print(f"wrote {path}")
            n_dis = int(run.disagreements.size)
            if n_dis:
                shown = ", ".join(str(i) for i in run.disagreements[:20])
                print(
                    f"l2f eval: error: the project's 'separated' disagrees with the "
                    f"independent verifier on {n_dis} case(s): {shown}",
                    file=sys.stderr,
                )
    except ValueError as exc:
        return fail(str(exc))
    if args.summary_json:
        out = Path(args.summary_json)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(
            json.dumps(
                {"meta": meta, "runs": [s.to_dict() for s in summaries]}, indent=2, default=str
            )
        )
    if n_dis:
        if args.sweep:
            print(
                f"l2f eval: error: {n_dis} verifier disagreement(s) in the sweep", file=sys.stderr
            )
        return EXIT_DISAGREEMENT
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
