"""Benchmark of the offline pipelines on conflicts sampled at other horizons, dts and deltas.

The paper (and every shipped model's training data) samples 4 s look-aheads at dt 0.1 s
(N = 40) with delta 0.1 m. Scenario sets made elsewhere need not: this bench writes, in
the shared scenario format (``docs/file-formats.md``), pairs of straight rest-to-rest
min-jerk legs through a common point (random headings 17-180 degrees apart, random
length and a lateral offset inside delta, so every case is a conflict) for each grid of
``--grids`` (``dt:span:delta`` [s, s, m]), runs ``./l2f eval`` on it for each policy,
and checks every result independently: the inputs re-simulated with the exact ZOH model
from the initial states must give the reported positions, stay in both tubes and the
input / velocity bounds, and keep delta at every step; the project's ``separated`` must
agree case by case.

Usage::

    python benchmarks/bench_other_grids.py [--cases 60] [--seed 1]
        [--grids 0.2:4:0.1 0.05:4:0.1 0.1:6:0.1 0.1:4:0.25] [--policies greedy lstm]
        [--out runs/bench/other_grids.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("l2f_core", "l2f_deconflict", "l2f_planner", "l2f_sim"):
    sys.path.insert(0, str(ROOT / "ros2_ws" / "src" / pkg))

from l2f_core.min_jerk import rest_to_rest  # noqa: E402
from l2f_deconflict.eval_cli import main as l2f_eval  # noqa: E402

RHO_OVER_DELTA = 1.5


def conflicts(m: int, dt: float, span: float, delta: float, seed: int) -> dict:
    """``m`` conflicting pairs on the grid (dt, span), as a scenario file's arrays."""
    rng = np.random.default_rng(seed)
    x1, x2 = [], []
    while len(x1) < m:
        centre = rng.uniform(-0.5, 0.5, 3) + [0.0, 0.0, 1.5]
        heading = rng.uniform(0.0, 2.0 * np.pi)
        between = rng.uniform(0.3, np.pi)
        length = rng.uniform(1.0, 3.0)
        legs = []
        for h, shift in ((heading, 0.0), (heading + between, rng.uniform(-0.3, 0.3) * delta)):
            d = np.array([np.cos(h), np.sin(h), rng.uniform(-0.2, 0.2)])
            p, v = rest_to_rest(
                centre - length / 2 * d + shift, centre + length / 2 * d + shift, span, dt
            )
            legs.append(np.hstack([p, v]))
        if np.abs(legs[0][:, 0:3] - legs[1][:, 0:3]).max(axis=1).min() < delta:
            x1.append(legs[0])
            x2.append(legs[1])
    rho = np.full(m, RHO_OVER_DELTA * delta)
    return {
        "dt": np.float64(dt),
        "delta": np.float64(delta),
        "x1": np.array(x1),
        "x2": np.array(x2),
        "rho1": rho,
        "rho2": rho.copy(),
    }


def _resimulated(x0: np.ndarray, u: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    p, v = [x0[0:3].copy()], [x0[3:6].copy()]
    for uk in u:
        p.append(p[-1] + dt * v[-1] + 0.5 * dt * dt * uk)
        v.append(v[-1] + dt * uk)
    return np.array(p), np.array(v)


def check(scenario: dict, result) -> tuple[int, int]:
    """(cases separated on the independent re-simulation, cases whose verdict agrees)."""
    dt, delta = float(scenario["dt"]), float(scenario["delta"])
    tol = 1e-5
    separated = agree = 0
    for i in range(result["p1"].shape[0]):
        ok = True
        flown = []
        for j in (1, 2):
            x, u = scenario[f"x{j}"][i], result[f"u{j}"][i]
            p, v = _resimulated(x[0], u, dt)
            ok &= np.abs(p - result[f"p{j}"][i]).max() <= tol
            ok &= np.abs(p - x[:, 0:3]).max() <= float(result[f"rho{j}"][i]) + tol
            ok &= np.abs(u).max() <= float(result["u_max"]) + 1e-9
            ok &= np.abs(v).max() <= float(result["v_max"]) + tol
            flown.append(p)
        ok &= np.abs(flown[0] - flown[1]).max(axis=1).min() >= delta - tol
        separated += bool(ok)
        agree += bool(ok) == bool(result["separated"][i])
    return separated, agree


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=60)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument(
        "--grids", nargs="+", default=["0.2:4:0.1", "0.05:4:0.1", "0.1:6:0.1", "0.1:4:0.25"]
    )
    ap.add_argument("--policies", nargs="+", default=["greedy", "lstm"])
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "bench" / "other_grids.json")
    args = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for grid in args.grids:
            dt, span, delta = (float(v) for v in grid.split(":"))
            scenario = conflicts(args.cases, dt, span, delta, args.seed)
            path = Path(tmp) / f"grid_{len(rows)}.npz"
            np.savez(path, **scenario)
            for policy in args.policies:
                out = Path(tmp) / f"{path.stem}_{policy}.npz"
                t0 = time.perf_counter()
                status = l2f_eval(
                    ["--scenarios", str(path), "--policy", policy, "--out", str(out)]
                    + ["--no-progress"]
                )
                row = {"dt_s": dt, "span_s": span, "delta_m": delta, "policy": policy}
                row["n_steps"] = int(round(span / dt))
                row["wall_s"] = time.perf_counter() - t0
                if status != 0 or not out.is_file():
                    row["error"] = f"l2f eval exited {status}"
                else:
                    with np.load(out) as result:
                        sep, agree = check(scenario, result)
                        row["project_separated"] = int(result["separated"].sum())
                        row["time_s_p50"] = float(np.median(result["time_s"]))
                    row.update(cases=args.cases, separated=sep, verdicts_agree=agree)
                rows.append(row)
    print(f"{'dt s':>6s} {'N':>4s} {'delta':>6s} {'policy':>10s} {'sep':>9s} {'agree':>6s} p50 ms")
    for r in rows:
        head = f"{r['dt_s']:6.2f} {r['n_steps']:4d} {r['delta_m']:6.2f} {r['policy']:>10s}"
        if "error" in r:
            print(f"{head}  {r['error']}")
            continue
        print(
            f"{head} {r['separated']:4d}/{r['cases']:<4d} {r['verdicts_agree']:6d} "
            f"{r['time_s_p50'] * 1e3:6.2f}"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    doc = {
        "machine": platform.platform(),
        "python": platform.python_version(),
        "argv": sys.argv[1:] if argv is None else list(argv),
        "rho_over_delta": RHO_OVER_DELTA,
        "rows": rows,
    }
    args.out.write_text(json.dumps(doc, indent=2))
    print(f"wrote {args.out}")
    return 0 if all("error" not in r and r["verdicts_agree"] == r["cases"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
