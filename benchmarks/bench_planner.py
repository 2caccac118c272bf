"""Planning time and quality: centralised Fly-by-logic versus independent per-UAS planning.

Reproduces the paper's case-study measurement (Sec. "Case study": 100 initial conditions,
centralised planning 0.35 s on average versus 0.1 s per UAS planned independently and in
parallel, a 3.5x speed-up) and extends it to a scalable mission.

Missions:

* ``case_study_4uas``: the shipped case-study mission file, with every initial position
  perturbed uniformly within ``+-spread`` (seeded) for each of ``--count`` trials;
* ``circle_<n>``: ``n`` UAS on a circle swapping to the antipodal goal around a central
  pillar (:func:`l2f_planner.generators.circle_swap_mission`), for each ``n`` in ``--uas``;
  ``--count`` trials for ``n <= 4``, ``--count-large`` above.

Per trial, the independent planner runs every UAS on a persistent pool of ``--workers``
processes (the paper: "independently (and in parallel)"), the centralised one solves the
joint problem with the ``C(n, 2)`` separation terms in this process. Both use the same
:class:`PlannerConfig` and seeds. Timings exclude the one-off NLP build (each problem
structure is compiled once and re-used; reported separately as ``build_s``):

* ``per_uas_ms``: one UAS's independent planning call (set-up and all its starts);
* ``per_uas_ipopt_ms`` / ``per_uas_setup_ms``: the part of it inside IPOPT / the rest
  (first guess, detours, screening, shifts, checks); ``ipopt_share`` their ratio of sums,
  and ``nlp_build_s`` the one-off build of the NLP (CasADi functions, IPOPT set-up);
* ``fleet_wall_ms``: wall-clock of the whole parallel independent call;
* ``central_ms``: the joint solve;
* ``*_cpu_ms``: the same solves' CPU time, a figure less sensitive to other processes
  time-slicing this shared machine;
* ``speedup``: mean centralised time over mean per-UAS independent time (the paper's
  ratio), the same ratio of medians, and of mean CPU times (``cpu_mean``).

Quality: ``sat``, the fraction of UAS plans meeting their own mission (rho > 0);
``A1``, the fraction with rho >= delta / 2 (Assumption 1); for the centralised plans also
``joint_sat``, the fraction of trials whose joint mission (separation included) holds;
``conflict_trials``, the number of trials whose independent plans have a conflict
(Definition 1, delta = 0.1 m) and ``conflict_pairs`` the total number of such pairs.

Usage::

    python benchmarks/bench_planner.py [--count 100] [--count-large 10] [--uas 2 4 8 16]
        [--workers 2] [--seed 0] [--spread 0.2] [--starts 3] [--no-centralised-above 16]
        [--faithful] [--detours fallback|ranked|off] [--free-end] [--skip-case-study]
        [--out runs/bench/bench_planner.json]

``--faithful`` turns off this project's two planner improvements (screening noisy initial
guesses by exact robustness; skipping further starts once rho >= delta / 2), leaving
plain seeded multi-start Fly-by-logic.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

_SRC = Path(__file__).resolve().parents[1] / "ros2_ws" / "src"
for _pkg in ("l2f_core", "l2f_planner", "l2f_deconflict"):
    if str(_SRC / _pkg) not in sys.path:
        sys.path.insert(0, str(_SRC / _pkg))

from l2f_planner.fleet import plan_centralised, plan_independent  # noqa: E402
from l2f_planner.fly_by_logic import DetourMode, PlannerConfig, PlanStatus  # noqa: E402
from l2f_planner.generators import (  # noqa: E402
    circle_swap_mission,
    perturbed_initial_positions,
)
from l2f_planner.mission import Mission, load_mission  # noqa: E402

CASE_STUDY = _SRC / "l2f_planner" / "missions" / "case_study_4uas.yaml"
PAPER = {"central_s": 0.35, "per_uas_s": 0.1, "speedup": 3.5}
"""The paper's case-study figures (average over 100 initial conditions)."""


def _stats(values) -> dict:
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return {}
    return {
        "min": float(v.min()),
        "mean": float(v.mean()),
        "p50": float(np.median(v)),
        "p99": float(np.percentile(v, 99)),
        "max": float(v.max()),
        "n": int(v.size),
    }


def bench_mission(mission: Mission, count: int, args, pool, centralised: bool) -> dict:
    """Run ``count`` perturbed trials of one mission; returns the JSON record."""
    # --faithful: plain multi-start (no guess screening) and every start run (no stop at
    # Assumption 1), i.e. the planner without this project's two improvements
    config = PlannerConfig(
        n_starts=args.starts,
        n_candidates=0 if args.faithful else 16,
        detours=DetourMode(args.detours),
        end_at_rest=not args.free_end,
    )
    stop = not args.faithful
    ics = perturbed_initial_positions(mission, count, args.spread, args.seed)
    # Warm-up: compile the NLPs here and in the workers (excluded from the timings anyway).
    t0 = time.perf_counter()
    nlp_build_ind = max(
        plan_independent(
            mission, config, seed=args.seed, executor=pool, stop_at_assumption1=stop
        ).build_time_s
        for _ in range(2)  # both workers of a 2-process pool
    )
    build_ind = time.perf_counter() - t0
    build_cen = nlp_build_cen = 0.0
    if centralised:
        t0 = time.perf_counter()
        nlp_build_cen = plan_centralised(
            mission, config, seed=args.seed, stop_at_assumption1=stop
        ).build_time_s
        build_cen = time.perf_counter() - t0

    per_uas, fleet_wall, central, rho_i, rho_c = [], [], [], [], []
    per_uas_cpu, central_cpu, per_uas_ipopt, central_ipopt = [], [], [], []
    sat_i, sat_c, a1_i, a1_c, joint_c, conflict_trials, conflict_pairs = ([] for _ in range(7))
    iters_i, iters_c = [], []
    for k in range(count):
        m = mission.with_initial_positions(ics[k])
        ind = plan_independent(
            m, config, seed=args.seed + k, executor=pool, stop_at_assumption1=stop
        )
        per_uas.extend(ind.plan_time_s.tolist())
        per_uas_cpu.extend(ind.plan_cpu_s.tolist())
        per_uas_ipopt.extend(ind.ipopt_time_s.tolist())
        fleet_wall.append(ind.wall_time_s)
        rho_i.extend(ind.rho.tolist())
        sat_i.extend(s is PlanStatus.SATISFIED for s in ind.statuses)
        a1_i.extend(ind.meets_assumption1().tolist())
        iters_i.extend(ind.iterations.tolist())
        conflict_trials.append(bool(ind.conflicts))
        conflict_pairs.append(len(ind.conflicts))
        if centralised:
            cen = plan_centralised(m, config, seed=args.seed + k, stop_at_assumption1=stop)
            central.append(cen.plan_time_s[0])
            central_cpu.append(cen.plan_cpu_s[0])
            central_ipopt.append(cen.ipopt_time_s[0])
            rho_c.extend(cen.rho.tolist())
            sat_c.extend(s is PlanStatus.SATISFIED for s in cen.statuses)
            a1_c.extend(cen.meets_assumption1().tolist())
            joint_c.append(cen.rho_mission > 0 and not cen.conflicts)
            iters_c.append(int(cen.iterations[0]))
    rec = {
        "mission": mission.name,
        "n_uas": len(mission.uas),
        "count": count,
        "independent": {
            "per_uas_ms": _stats(1e3 * np.asarray(per_uas)),
            "per_uas_cpu_ms": _stats(1e3 * np.asarray(per_uas_cpu)),
            "per_uas_ipopt_ms": _stats(1e3 * np.asarray(per_uas_ipopt)),
            "per_uas_setup_ms": _stats(1e3 * (np.asarray(per_uas) - np.asarray(per_uas_ipopt))),
            "ipopt_share": float(np.sum(per_uas_ipopt) / np.sum(per_uas)),
            "nlp_build_s": nlp_build_ind,
            "fleet_wall_ms": _stats(1e3 * np.asarray(fleet_wall)),
            "rho_m": _stats(rho_i),
            "iterations": _stats(iters_i),
            "sat": float(np.mean(sat_i)),
            "A1": float(np.mean(a1_i)),
            "conflict_trials": int(np.sum(conflict_trials)),
            "conflict_pairs": int(np.sum(conflict_pairs)),
            "warmup_s": build_ind,
        },
    }
    if centralised:
        mean_ratio = float(np.mean(central) / np.mean(per_uas))
        rec["centralised"] = {
            "central_ms": _stats(1e3 * np.asarray(central)),
            "central_cpu_ms": _stats(1e3 * np.asarray(central_cpu)),
            "central_ipopt_ms": _stats(1e3 * np.asarray(central_ipopt)),
            "ipopt_share": float(np.sum(central_ipopt) / np.sum(central)),
            "nlp_build_s": nlp_build_cen,
            "rho_m": _stats(rho_c),
            "iterations": _stats(iters_c),
            "sat": float(np.mean(sat_c)),
            "A1": float(np.mean(a1_c)),
            "joint_sat": float(np.mean(joint_c)),
            "warmup_s": build_cen,
        }
        rec["speedup"] = {
            "mean": mean_ratio,
            "p50": float(np.median(central) / np.median(per_uas)),
            "cpu_mean": float(np.mean(central_cpu) / np.mean(per_uas_cpu)),
        }
    return rec


def _row(rec: dict) -> str:
    ind = rec["independent"]
    cen = rec.get("centralised")
    pu = ind["per_uas_ms"]
    cells = [
        f"{rec['mission']:<16}",
        f"{rec['n_uas']:>3}",
        f"{rec['count']:>4}",
        f"{pu['p50']:>7.1f}",
        f"{pu['p99']:>7.1f}",
        f"{pu['mean']:>7.1f}",
        f"{ind['fleet_wall_ms']['p50']:>7.1f}",
    ]
    if cen:
        c = cen["central_ms"]
        cells += [
            f"{c['p50']:>8.1f}",
            f"{c['p99']:>8.1f}",
            f"{c['mean']:>8.1f}",
            f"{rec['speedup']['mean']:>6.1f}x",
        ]
    else:
        cells += [f"{'-':>8}"] * 3 + [f"{'-':>7}"]
    cells += [
        f"{ind['sat']:>5.2f}",
        f"{ind['A1']:>5.2f}",
        f"{cen['sat'] if cen else float('nan'):>5.2f}",
        f"{cen['A1'] if cen else float('nan'):>5.2f}",
        f"{cen['joint_sat'] if cen else float('nan'):>5.2f}",
        f"{ind['conflict_trials']:>4}/{rec['count']:<4}",
        f"{ind['conflict_pairs']:>5}",
    ]
    return " ".join(cells)


def _split(rec: dict) -> str:
    """Second line of a record: set-up versus IPOPT, and the one-off NLP builds."""
    ind = rec["independent"]
    text = (
        f"  per UAS: set-up p50 {ind['per_uas_setup_ms']['p50']:.1f} ms, IPOPT p50 "
        f"{ind['per_uas_ipopt_ms']['p50']:.1f} ms (IPOPT {100 * ind['ipopt_share']:.0f} % of "
        f"the total), NLP build {ind['nlp_build_s']:.2f} s"
    )
    cen = rec.get("centralised")
    if cen:
        text += (
            f"; centralised: IPOPT {100 * cen['ipopt_share']:.0f} %, NLP build "
            f"{cen['nlp_build_s']:.2f} s"
        )
    return text


HEADER = (
    "mission            U    K  ind p50 ind p99 indmean wall p50  cen p50  cen p99 "
    " cenmean speedup i.sat  i.A1 c.sat  c.A1 joint conflicts pairs"
)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; writes JSON to ``--out`` and prints a table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=100, help="trials for the case study, n <= 4")
    ap.add_argument("--count-large", type=int, default=10, help="trials for n > 4")
    ap.add_argument(
        "--uas",
        type=int,
        nargs="*",
        default=[2, 4, 8, 16],
        help="circle-swap sizes (empty: case study only)",
    )
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--spread", type=float, default=0.2, help="initial-position perturbation half width [m]"
    )
    ap.add_argument("--starts", type=int, default=PlannerConfig.n_starts)
    ap.add_argument(
        "--no-centralised-above",
        type=int,
        default=16,
        help="skip centralised planning for more UAS than this",
    )
    ap.add_argument("--skip-case-study", action="store_true")
    ap.add_argument(
        "--faithful",
        action="store_true",
        help="no guess screening, no early stop at rho >= delta/2",
    )
    ap.add_argument(
        "--detours",
        choices=[m.value for m in DetourMode],
        default=PlannerConfig.detours.value,
        help="how obstacle-detour guesses enter the starts (PlannerConfig.detours)",
    )
    ap.add_argument(
        "--free-end",
        action="store_true",
        help="last spline segment free-end (plans fly on) instead of ending at rest",
    )
    ap.add_argument("--out", default="runs/bench/bench_planner.json")
    args = ap.parse_args(argv)

    records = []
    jobs: list[tuple[Mission, int]] = []
    if not args.skip_case_study:
        jobs.append((load_mission(CASE_STUDY), args.count))
    for n in args.uas:
        jobs.append((circle_swap_mission(n), args.count if n <= 4 else args.count_large))
    t_start = time.perf_counter()
    print(HEADER)
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for mission, count in jobs:
            rec = bench_mission(
                mission,
                count,
                args,
                pool,
                centralised=len(mission.uas) <= args.no_centralised_above,
            )
            records.append(rec)
            print(_row(rec), flush=True)
            print(_split(rec), flush=True)
    out = {
        "benchmark": "bench_planner",
        "argv": sys.argv[1:] if argv is None else argv,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "paper": PAPER,
        "config": {
            "starts": args.starts,
            "workers": args.workers,
            "spread_m": args.spread,
            "faithful": args.faithful,
            "detours": args.detours,
            "end_at_rest": not args.free_end,
            "seed": args.seed,
        },
        "total_s": time.perf_counter() - t_start,
        "results": records,
    }
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2))
    print(
        f"times in ms; speedup = mean centralised / mean per-UAS independent "
        f"(paper: {PAPER['speedup']}x); wrote {path}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
