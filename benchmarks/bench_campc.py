"""Benchmark of the deconfliction core: CA-MPC warm solves, L2F pipelines, the MILP.

Measures, on generated conflicts (the scenario generator's families, else a built-in
fallback):

* CA-MPC_1 warm solve time (bounds update + solve + exact re-simulation) for greedy
  decisions, per LP backend (HiGHS; OSQP without its HiGHS fallback, whose convergence
  rate is reported too), solved case after case on one persistent solver;
* every pipeline end to end (decisions + CA-MPCs + exact check): time p50 / p99 and
  separation rate;
* the centralised MILP: solve time and feasibility, per objective, on a subset.

Targets (issue "Deconfliction core"): CA-MPC warm p50 <= 1 ms; greedy L2F end to end
p50 <= 3 ms, p99 <= 10 ms.

Usage::

    python benchmarks/bench_campc.py [--cases 300] [--milp-cases 40] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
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
from l2f_deconflict.campc import CampcConfig, CampcSolver, CampcStatus, LpBackend  # noqa: E402
from l2f_deconflict.case import ConflictCase  # noqa: E402
from l2f_deconflict.milp import MilpConfig, MilpObjective, solve_milp  # noqa: E402
from l2f_deconflict.policies import greedy_decisions  # noqa: E402
from l2f_deconflict.registry import make_pipeline  # noqa: E402

TARGETS = {"campc_warm_p50_ms": 1.0, "greedy_l2f_p50_ms": 3.0, "greedy_l2f_p99_ms": 10.0}


def _stats(values_s) -> dict:
    v = np.asarray(values_s, dtype=float) * 1e3
    if v.size == 0:
        return {"n": 0}
    return {
        "n": int(v.size),
        "p50_ms": float(np.median(v)),
        "p99_ms": float(np.percentile(v, 99)),
        "mean_ms": float(v.mean()),
        "max_ms": float(v.max()),
    }


def _fallback_cases(count: int, seed: int, rho: float) -> list[ConflictCase]:
    """Straight min-jerk crossings / head-on / overtaking legs meeting at mid-horizon."""
    from l2f_core.geometry import in_conflict
    from l2f_core.min_jerk import rest_to_rest

    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        c = np.array([0, 0, 1.5]) + rng.uniform(-0.5, 0.5, 3)
        a = rng.uniform(0, 2 * np.pi)
        b = a + rng.choice([np.pi / 2, np.pi, 0.0]) + rng.uniform(-0.3, 0.3)
        legs = []
        for ang, half in ((a, 1.2), (b, 1.2 if len(out) % 3 else 0.6)):
            d = np.array([np.cos(ang), np.sin(ang), 0.0])
            p, v = rest_to_rest(
                c - half * d + rng.uniform(-0.04, 0.04, 3),
                c + half * d + rng.uniform(-0.04, 0.04, 3),
                4.0,
                0.1,
            )
            legs.append(np.hstack([p, v]))
        x1, x2 = legs
        if in_conflict(x1[:, :3], x2[:, :3], 0.1) and np.max(np.abs(x1[0, :3] - x2[0, :3])) > 0.1:
            out.append(ConflictCase(x1, x2, rho, rho, 0.1, 0.1))
    return out


def load_cases(families, count, seed, rho_over_delta):
    """``count`` cases spread over ``families``; returns (cases, family label per case)."""
    try:
        from l2f_deconflict.scenarios import generate
    except ImportError:
        generate = None
    cases, labels = [], []
    per = max(1, count // len(families))
    for i, fam in enumerate(families):
        if generate is not None:
            s = generate(fam, per, seed + i)
            for k in range(s.x1.shape[0]):
                rho1 = s.delta * rho_over_delta if rho_over_delta else s.rho1[k]
                rho2 = s.delta * rho_over_delta if rho_over_delta else s.rho2[k]
                cases.append(ConflictCase(s.x1[k], s.x2[k], rho1, rho2, s.delta, s.dt))
                labels.append(fam)
        else:
            rho = 0.1 * (rho_over_delta or 0.55)
            cases += _fallback_cases(per, seed + i, rho)
            labels += ["builtin"] * per
    return cases, labels


def bench_campc(model, cases, backend):
    """CA-MPC_1 warm solves for greedy decisions on one persistent solver."""
    cfg = CampcConfig(backend=backend, osqp_fallback=False)
    solver = CampcSolver(model, cases[0].n_steps, -1, config=cfg)
    c0 = cases[0]
    # first (cold) solve builds the model; it is not counted
    solver.solve(c0.x1, model.replay_plan(c0.x2), c0.rho1, greedy_decisions(c0.z, c0.delta))
    times, iters, statuses = [], [], Counter()
    for c in cases:
        d = greedy_decisions(c.z, c.delta)
        xa = model.replay_plan(c.x2)
        r = solver.solve(c.x1, xa, c.rho1, d, c.delta)
        statuses[r.status.value] += 1
        if r.status is CampcStatus.OPTIMAL:
            times.append(r.solve_time_s)
            iters.append(r.iterations)
    out = _stats(times)
    out["iterations_p50"] = float(np.median(iters)) if iters else None
    out["status_counts"] = dict(statuses)
    out["converged_fraction"] = statuses["optimal"] / len(cases)
    return out


def bench_pipeline(model, cases, labels, name, **options):
    """End-to-end times and separation of one pipeline."""
    pipe = make_pipeline(name, model, seed=0, **options)
    times, sep, status = [], [], Counter()
    by_family: dict[str, list[bool]] = {}
    for c, lab in zip(cases, labels):
        r = pipe.resolve(c)
        times.append(r.time_s)
        sep.append(r.separated)
        status[r.status.value] += 1
        by_family.setdefault(lab, []).append(r.separated)
    out = _stats(times)
    out["separation_rate"] = float(np.mean(sep))
    out["separation_by_family"] = {k: float(np.mean(v)) for k, v in by_family.items()}
    out["status_counts"] = dict(status)
    return out


def bench_milp(model, cases, objective, time_limit):
    """MILP solve time and feasibility."""
    cfg = MilpConfig(objective=objective, time_limit=time_limit)
    times, status, nbin = [], Counter(), []
    for c in cases:
        r = solve_milp(c, model, config=cfg)
        times.append(r.solve_time_s)
        status[r.status.value] += 1
        nbin.append(r.n_binaries)
    out = _stats(times)
    out["status_counts"] = dict(status)
    out["feasible_fraction"] = float(
        np.mean([s in ("optimal", "feasible") for s in status.elements()])
    )
    out["binaries_p50"] = float(np.median(nbin))
    return out


def main(argv=None) -> int:
    """Run the benchmark, print a table and write JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=300)
    ap.add_argument("--milp-cases", type=int, default=40)
    ap.add_argument("--milp-time-limit", type=float, default=30.0)
    ap.add_argument(
        "--families",
        default="paper,crossing,head_on,overtaking,hard_parallel,hard_offcentre",
    )
    ap.add_argument(
        "--rho-over-delta",
        type=float,
        default=0.5,
        help="tube radius / delta (0: the scenario file's radii)",
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--pipelines",
        default="random,greedy,greedy-joint,greedy-plus,greedy-plus-seq",
        help="pipelines timed on all cases (milp ones run on the MILP subset)",
    )
    ap.add_argument("--backends", default="highs,osqp", help="LP backends of the pipelines")
    ap.add_argument("--out", default="runs/bench/bench_campc.json")
    args = ap.parse_args(argv)

    model = DoubleIntegrator()
    families = [f for f in args.families.split(",") if f]
    t0 = time.perf_counter()
    cases, labels = load_cases(families, args.cases, args.seed, args.rho_over_delta)
    gen_s = time.perf_counter() - t0
    print(
        f"{len(cases)} cases ({', '.join(families)}), rho/delta = {args.rho_over_delta}, "
        f"generated in {gen_s:.1f} s"
    )
    res: dict = {
        "config": vars(args),
        "n_cases": len(cases),
        "platform": {"python": platform.python_version(), "machine": platform.machine()},
        "targets": TARGETS,
        "campc_warm": {},
        "pipelines": {},
        "milp": {},
    }
    for be in LpBackend:
        res["campc_warm"][be.value] = bench_campc(model, cases, be)
    backends = [LpBackend(b) for b in args.backends.split(",") if b]
    for name in [p for p in args.pipelines.split(",") if p]:
        for be in backends:
            key = f"{name}[{be.value}]"
            res["pipelines"][key] = bench_pipeline(model, cases, labels, name, backend=be.value)
    # MILP subset: evenly spaced over the families
    idx = np.linspace(0, len(cases) - 1, min(args.milp_cases, len(cases))).astype(int)
    sub = [cases[i] for i in idx]
    sub_labels = [labels[i] for i in idx]
    for obj in MilpObjective:
        res["milp"][obj.value] = bench_milp(model, sub, obj, args.milp_time_limit)
    for name in ("greedy", "greedy-plus", "greedy-plus-seq"):
        res["pipelines"][f"{name}[highs]@milp-subset"] = bench_pipeline(
            model, sub, sub_labels, name, backend="highs"
        )
    mcfg = MilpConfig(objective=MilpObjective.FEASIBILITY, time_limit=args.milp_time_limit)
    res["pipelines"]["milp[highs]@milp-subset"] = bench_pipeline(
        model, sub, sub_labels, "milp", backend="highs", milp_config=mcfg
    )
    res["pipelines"]["milp-central@milp-subset"] = bench_pipeline(
        model, sub, sub_labels, "milp-central", milp_config=mcfg
    )
    g = res["campc_warm"]["highs"]
    gl = res["pipelines"].get("greedy[highs]", {})
    res["load_average"] = list(__import__("os").getloadavg())
    res["target_check"] = {
        "campc_warm_p50_ms[highs]": [g.get("p50_ms"), g.get("p50_ms", 1e9) <= 1.0],
        "campc_warm_p50_ms[osqp]": [
            res["campc_warm"]["osqp"].get("p50_ms"),
            res["campc_warm"]["osqp"].get("p50_ms", 1e9) <= 1.0,
        ],
        "greedy_l2f_p50_ms[highs]": [gl.get("p50_ms"), gl.get("p50_ms", 1e9) <= 3.0],
        "greedy_l2f_p99_ms[highs]": [gl.get("p99_ms"), gl.get("p99_ms", 1e9) <= 10.0],
    }

    print(f"\n{'CA-MPC_1 warm (greedy d)':34s} {'n':>5s} {'p50 ms':>8s} {'p99 ms':>8s}  extra")
    for be, s in res["campc_warm"].items():
        print(
            f"{be:34s} {s.get('n', 0):5d} {s.get('p50_ms', float('nan')):8.3f} "
            f"{s.get('p99_ms', float('nan')):8.3f}  converged {s['converged_fraction']:.3f}, "
            f"iters p50 {s['iterations_p50']}"
        )
    print(f"\n{'pipeline':34s} {'n':>5s} {'p50 ms':>8s} {'p99 ms':>8s}  separation")
    for k, s in res["pipelines"].items():
        print(
            f"{k:34s} {s['n']:5d} {s['p50_ms']:8.3f} {s['p99_ms']:8.3f}  "
            f"{s['separation_rate']:.3f}"
        )
    print(f"\n{'MILP (subset)':34s} {'n':>5s} {'p50 ms':>8s} {'p99 ms':>8s}  feasible")
    for k, s in res["milp"].items():
        print(
            f"{k:34s} {s['n']:5d} {s['p50_ms']:8.1f} {s['p99_ms']:8.1f}  "
            f"{s['feasible_fraction']:.3f} {s['status_counts']}"
        )
    print("\ntargets:", json.dumps(res["target_check"]))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
