"""Benchmark of the CA-MPC input objective: the paper's pure-slack LP vs the smooth LPs.

The paper's CA-MPC (``min sum_k lambda_k``) returns simplex vertices whose inputs jump
between ``+-u_max`` from one step to the next. The smooth variants (``CampcConfig``
``input_weight`` / ``input_rate_weight``) keep the same slack optimum and, among the
slack-optimal solutions, minimise ``w_u sum|u - u_plan|_1 (+ w_du sum|u_{k+1} - u_k|_1)``.

Measured on generated conflicts (families paper, head_on, crossing by default):

* pipelines end to end (``greedy`` vs ``greedy-smooth`` vs ``greedy-smooth-rate``, HiGHS):
  separation rate, agreement of the verdict and of Algorithm 1's branch with ``greedy``,
  and over both UAS's applied inputs: total variation ``sum_k |u_{k+1} - u_k|_1``
  [m/s^2], largest step ``max |u_{k+1} - u_k|``, ``max |u|``, ``max |u - u_plan|``, the
  largest position deviation from the plan [m], and wall time p50 / p99;
* CA-MPC_1 alone (greedy decisions, one persistent solver): the two exact methods
  (``weighted`` then verified, ``lexicographic`` two-phase), their LP solves per call,
  the slack difference to the faithful LP, and time p50 / p99; OSQP on a subset.

Usage::

    python benchmarks/bench_campc_smooth.py [--cases 300] [--osqp-cases 30] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("l2f_core", "l2f_deconflict", "l2f_planner", "l2f_sim"):
    sys.path.insert(0, str(ROOT / "ros2_ws" / "src" / pkg))

from l2f_core.model import DoubleIntegrator  # noqa: E402
from l2f_deconflict.campc import (  # noqa: E402
    SMOOTH_RATE_PRESET_WEIGHT,
    CampcConfig,
    CampcSolver,
    SmoothMethod,
)
from l2f_deconflict.case import ConflictCase  # noqa: E402
from l2f_deconflict.policies import greedy_decisions  # noqa: E402
from l2f_deconflict.registry import make_pipeline  # noqa: E402
from l2f_deconflict.scenarios import generate  # noqa: E402


def _pct(values, scale: float = 1.0) -> dict:
    v = np.asarray(values, dtype=float) * scale
    n_all = int(v.size)
    v = v[np.isfinite(v)]  # a solve without a solution has nan inputs
    if v.size == 0:
        return {"n": 0, "n_non_finite": n_all}
    return {
        "n": int(v.size),
        "n_non_finite": n_all - int(v.size),
        "p50": float(np.median(v)),
        "p90": float(np.percentile(v, 90)),
        "p99": float(np.percentile(v, 99)),
        "max": float(v.max()),
        "mean": float(v.mean()),
    }


def load_cases(families, count, seed, rho_over_delta):
    """``count`` cases spread over ``families``; (cases, family label per case)."""
    cases, labels = [], []
    per = max(1, count // len(families))
    for i, fam in enumerate(families):
        s = generate(fam, per, seed + i)
        for k in range(s.x1.shape[0]):
            rho1 = s.delta * rho_over_delta if rho_over_delta else s.rho1[k]
            rho2 = s.delta * rho_over_delta if rho_over_delta else s.rho2[k]
            cases.append(ConflictCase(s.x1[k], s.x2[k], rho1, rho2, s.delta, s.dt))
            labels.append(fam)
    return cases, labels


def input_metrics(model, case, u1, u2, x1, x2) -> dict:
    """Smoothness and plan deviation of both UAS's applied inputs."""
    out = {"tv": 0.0, "max_step": 0.0, "max_u": 0.0, "max_du_plan": 0.0, "max_dp_plan": 0.0}
    for u, x, xp in ((u1, x1, case.x1), (u2, x2, case.x2)):
        up = model.plan_inputs(xp)
        du = np.abs(np.diff(u, axis=0))
        out["tv"] += float(du.sum())
        out["max_step"] = max(out["max_step"], float(du.max()))
        out["max_u"] = max(out["max_u"], float(np.abs(u).max()))
        out["max_du_plan"] = max(out["max_du_plan"], float(np.abs(u - up).max()))
        out["max_dp_plan"] = max(out["max_dp_plan"], float(np.abs(x[:, :3] - xp[:, :3]).max()))
    return out


def bench_pipelines(model, cases, labels, names, backend):
    """Each pipeline on every case; the first name is the reference of the agreements."""
    pipes = [make_pipeline(name, model, seed=0, backend=backend) for name in names]
    # Interleaved case by case, so that load on the shared machine hits all alike.
    by_pipe = [[] for _ in pipes]
    for c in cases:
        for rows, pipe in zip(by_pipe, pipes):
            rows.append(pipe.resolve(c))
    res, ref, ref_mets = {}, None, None
    for name, rows in zip(names, by_pipe):
        mets = [input_metrics(model, c, r.u1, r.u2, r.x1, r.x2) for c, r in zip(cases, rows)]
        sep = np.array([r.separated for r in rows])
        out = {
            "separation_rate": float(sep.mean()),
            "separation_by_family": {
                f: float(sep[[lab == f for lab in labels]].mean()) for f in sorted(set(labels))
            },
            "status_counts": dict(Counter(r.status.value for r in rows)),
            "time_ms": _pct([r.time_s for r in rows], 1e3),
        }
        for key in mets[0]:
            out[key] = _pct([m[key] for m in mets])
        # cases whose inputs jump by more than u_max between two samples (either UAS)
        out["step_above_u_max_fraction"] = float(
            np.mean([m["max_step"] > model.u_max[0] for m in mets])
        )
        if ref is None:
            ref, ref_mets = rows, mets
        else:
            same_sep = [a.separated == b.separated for a, b in zip(rows, ref)]
            out["verdict_agrees_with_ref"] = float(np.mean(same_sep))
            out["verdict_differs_cases"] = [i for i, s in enumerate(same_sep) if not s]
            out["status_agrees_with_ref"] = float(
                np.mean([a.status is b.status for a, b in zip(rows, ref)])
            )
            d1 = [abs(a.slack1 - b.slack1) for a, b in zip(rows, ref) if np.isfinite(b.slack1)]
            out["max_abs_slack1_diff_to_ref"] = float(max(d1)) if d1 else None
            # chatter: the reference's inputs jump by more than u_max in one step
            chatter = np.array([m["max_step"] > model.u_max[0] for m in ref_mets])
            tv_ref = np.array([m["tv"] for m in ref_mets])
            tv = np.array([m["tv"] for m in mets])
            out["ref_chatter_cases"] = int(chatter.sum())
            out["tv_strictly_lower_on_ref_chatter_cases"] = (
                float(np.mean(tv[chatter] < tv_ref[chatter])) if chatter.any() else None
            )
        res[f"{name}[{backend}]"] = out
    return res


def bench_campc1(model, cases, configs):
    """CA-MPC_1 with greedy decisions on one persistent solver per config."""
    n = cases[0].n_steps
    solvers = [CampcSolver(model, n, -1, config=cfg) for cfg in configs.values()]
    c0 = cases[0]
    for s in solvers:  # the first (cold) solve builds the models; not counted
        s.solve(c0.x1, model.replay_plan(c0.x2), c0.rho1, greedy_decisions(c0.z, c0.delta))
    by_cfg = [[] for _ in solvers]
    for c in cases:  # interleaved, as for the pipelines
        d = greedy_decisions(c.z, c.delta)
        xa = model.replay_plan(c.x2)
        for rows, s in zip(by_cfg, solvers):
            rows.append(s.solve(c.x1, xa, c.rho1, d, c.delta))
    res, base = {}, None
    for label, rows in zip(configs, by_cfg):
        out = {
            "time_ms": _pct([r.solve_time_s for r in rows], 1e3),
            "iterations": _pct([r.iterations for r in rows]),
            "lp_solves_mean": float(np.mean([r.lp_solves for r in rows])),
            "smoothed_fraction": float(np.mean([r.smoothed for r in rows])),
            "zero_slack_fraction": float(np.mean([r.zero_slack for r in rows])),
            "input_variation": _pct([r.input_variation for r in rows]),
            "input_deviation": _pct([r.input_deviation for r in rows]),
            "status_counts": dict(Counter(r.status.value for r in rows)),
            "backend_counts": dict(Counter(getattr(r.backend, "value", None) for r in rows)),
        }
        if base is None:
            base = rows
        else:
            ok = [(a, b) for a, b in zip(rows, base) if a.status.has_solution]
            dslack = [abs(a.slack - b.slack) for a, b in ok]
            out["max_abs_slack_diff_to_faithful"] = float(max(dslack))
            out["zero_slack_mismatches"] = int(sum(a.zero_slack != b.zero_slack for a, b in ok))
        res[label] = out
    return res


def main(argv=None) -> int:
    """Run the benchmark, print a table and write JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=300)
    ap.add_argument("--osqp-cases", type=int, default=30)
    ap.add_argument("--families", default="paper,head_on,crossing")
    ap.add_argument("--rho-over-delta", type=float, default=0.5, help="0: the file's radii")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--pipelines", default="greedy,greedy-smooth,greedy-smooth-rate")
    ap.add_argument("--out", default="runs/bench/bench_campc_smooth.json")
    args = ap.parse_args(argv)

    model = DoubleIntegrator()
    families = [f for f in args.families.split(",") if f]
    cases, labels = load_cases(families, args.cases, args.seed, args.rho_over_delta)
    print(f"{len(cases)} cases ({', '.join(families)}), rho/delta = {args.rho_over_delta}")
    t0 = time.perf_counter()
    res: dict = {
        "config": vars(args),
        "n_cases": len(cases),
        "platform": {"python": platform.python_version(), "machine": platform.machine()},
    }
    names = [p for p in args.pipelines.split(",") if p]
    res["pipelines"] = bench_pipelines(model, cases, labels, names, "highs")
    sm = CampcConfig.smooth()
    lex = SmoothMethod.LEXICOGRAPHIC
    configs = {
        "faithful[highs]": CampcConfig(),
        "smooth-weighted[highs]": sm,
        "smooth-lexicographic[highs]": CampcConfig.smooth(smooth_method=lex),
        "smooth-rate-weighted[highs]": CampcConfig.smooth(
            input_rate_weight=SMOOTH_RATE_PRESET_WEIGHT
        ),
        "smooth-rate-lexicographic[highs]": CampcConfig.smooth(
            input_rate_weight=SMOOTH_RATE_PRESET_WEIGHT, smooth_method=lex
        ),
    }
    res["campc1"] = bench_campc1(model, cases, configs)
    if args.osqp_cases > 0:
        idx = np.linspace(0, len(cases) - 1, min(args.osqp_cases, len(cases))).astype(int)
        sub = [cases[i] for i in idx]
        res["campc1_osqp_subset"] = bench_campc1(
            model,
            sub,
            {
                "faithful[osqp]": CampcConfig(backend="osqp"),
                "smooth-weighted[osqp]": CampcConfig.smooth(backend="osqp"),
                "smooth-weighted[osqp, no fallback]": CampcConfig.smooth(
                    backend="osqp", osqp_fallback=False
                ),
            },
        )
    res["wall_s"] = time.perf_counter() - t0
    res["load_average"] = list(os.getloadavg())

    print(
        f"\n{'pipeline':28s} {'sep':>6s} {'agree':>6s} {'TV p50':>8s} {'TV p99':>8s} "
        f"{'step p50':>8s} {'step max':>8s} {'|u| p50':>8s} {'du_pl max':>9s} "
        f"{'dp_pl max':>9s} {'t p50':>7s} {'t p99':>7s} {'jump>umax':>9s}"
    )
    for k, s in res["pipelines"].items():
        print(
            f"{k:28s} {s['separation_rate']:6.3f} {s.get('verdict_agrees_with_ref', 1.0):6.3f} "
            f"{s['tv']['p50']:8.2f} {s['tv']['p99']:8.2f} {s['max_step']['p50']:8.2f} "
            f"{s['max_step']['max']:8.2f} {s['max_u']['p50']:8.2f} "
            f"{s['max_du_plan']['max']:9.2f} {s['max_dp_plan']['max']:9.3f} "
            f"{s['time_ms']['p50']:7.2f} {s['time_ms']['p99']:7.2f} "
            f"{s['step_above_u_max_fraction']:9.3f}"
        )
    for part in ("campc1", "campc1_osqp_subset"):
        if part not in res:
            continue
        print(
            f"\n{'CA-MPC_1 (' + part + ')':36s} {'n':>4s} {'t p50':>7s} {'t p99':>7s} "
            f"{'solves':>6s} {'smooth':>6s} {'TV p50':>8s} {'dslack max':>10s}"
        )
        for k, s in res[part].items():
            ds = s.get("max_abs_slack_diff_to_faithful")
            print(
                f"{k:36s} {s['time_ms']['n']:4d} {s['time_ms']['p50']:7.2f} "
                f"{s['time_ms']['p99']:7.2f} {s['lp_solves_mean']:6.2f} "
                f"{s['smoothed_fraction']:6.3f} {s['input_variation']['p50']:8.2f} "
                f"{'' if ds is None else f'{ds:.1e}':>10s}"
            )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2))
    print(f"\nwrote {out} ({res['wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
