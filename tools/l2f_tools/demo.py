"""``./l2f demo``: the paper's 4-UAS case study, closed loop, through the whole L2F stack.

1. ``./l2f sim case_study_4uas``: every UAS plans its mission independently (Fly-by-logic);
   the simulator node (PyBullet Crazyflies) and per UAS a planner, a trajectory-broadcast and
   a CA-MPC node run over DDS with the conflict-resolution service; the run is recorded
   into ``bag/`` (rosbag2, MCAP) and analysed into ``report.json``. ``--layout`` says how
   the UAS' nodes are grouped into processes (:data:`LAYOUTS`).
2. Beside the closed loop, Algorithm 1 resolves every conflicting pair of the same plans
   offline in the model, as the paper evaluates it.
3. A figure of the flight (``flight.png``) is drawn from the bag's odometry.

Prints a short summary and the run directory on the last line.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import itertools
import json
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]

LAYOUTS = {
    "host": "every UAS' three nodes in one uas_host process (--compose --uas-per-host N)",
    "uas": "one uas_host process per UAS (--compose)",
    "nodes": "one process per node",
}
"""How ``--layout`` groups the UAS' nodes. ``host`` (default): on this 2-core machine the
exchanges of the case study then wait for no other process (``./l2f demo``: cycle latency
p50 23 ms, p99 52 ms, against p99 152-232 ms with ``--layout nodes``); every message still
goes through DDS."""


def _parse(argv):
    parser = argparse.ArgumentParser(prog="./l2f demo", description=__doc__.splitlines()[0])
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / f"demo-{stamp}")
    parser.add_argument("--scenario", default="case_study_4uas")
    parser.add_argument(
        "--policy",
        default="",
        help="conflict-resolution policy (default: the scenario's; the case study's is lstm)",
    )
    parser.add_argument(
        "--layout",
        choices=tuple(LAYOUTS),
        default="host",
        help="; ".join(f"{k}: {v}" for k, v in LAYOUTS.items()),
    )
    return parser.parse_args(argv)


def layout_arguments(layout: str, scenario: str) -> list[str]:
    """The ``./l2f sim`` arguments of a ``--layout``."""
    if layout == "nodes":
        return []
    if layout == "uas":
        return ["--compose"]
    from l2f_sim.scenario import load_scenario

    return ["--compose", "--uas-per-host", str(len(load_scenario(scenario).uas_ids))]


def resolve_pairs(plans: dict, delta: float, policy: str) -> list[dict]:
    """Algorithm 1 (offline, in the model) on every pair of plans in conflict."""
    from l2f_core.geometry import in_conflict, separation_inf
    from l2f_core.model import DoubleIntegrator
    from l2f_deconflict.case import ConflictCase
    from l2f_deconflict.registry import make_pipeline

    dt = float(plans["dt"])
    model = DoubleIntegrator(dt=dt)
    pipeline = make_pipeline(policy, model, seed=0)
    states = np.concatenate([plans["positions"], plans["velocities"]], axis=-1)
    ids = [int(i) for i in plans["uas_ids"]]
    out = []
    for a, b in itertools.combinations(range(len(ids)), 2):
        flown_a, flown_b = model.replay_plan(states[a]), model.replay_plan(states[b])
        if not in_conflict(flown_a[:, :3], flown_b[:, :3], delta):
            continue
        # The lower id is UAS 1 of the paper (it yields).
        case = ConflictCase(
            states[a],
            states[b],
            rho1=max(plans["rho"][a], 0.0),
            rho2=max(plans["rho"][b], 0.0),
            delta=delta,
            dt=dt,
        )
        res = pipeline.resolve(case)
        out.append(
            {
                "uas": [ids[a], ids[b]],
                "planned_min_separation_m": float(
                    separation_inf(flown_a[:, :3], flown_b[:, :3]).min()
                ),
                "resolved_min_separation_m": float(
                    separation_inf(res.x1[:, :3], res.x2[:, :3]).min()
                ),
                "separated": bool(res.separated),
                "status": res.status.name,
                "time_ms": 1e3 * float(res.time_s),
            }
        )
    return out


def main(argv=None) -> int:
    """Run the demo; the run directory is printed on the last line."""
    args = _parse(argv)
    out: Path = args.out
    from l2f_sim import sim_cli

    sim_log = io.StringIO()
    with contextlib.redirect_stdout(sim_log):
        policy = ["--policy", args.policy] if args.policy else []
        layout = layout_arguments(args.layout, args.scenario)
        code = sim_cli.main([args.scenario, "--out", str(out), *policy, *layout])
    print(sim_log.getvalue().rstrip().rsplit("\n", 1)[0])
    report_path = out / "report.json"
    if not report_path.is_file():
        print(f"./l2f demo: the closed-loop run wrote no report (exit {code})")
        return 1
    report = json.loads(report_path.read_text())
    delta = float(report["delta_m"])
    with np.load(out / "plan.npz") as data:
        plans = {k: data[k] for k in data.files}
    policy = report["deconfliction"]["policy"]  # what the closed loop flew
    report["offline_algorithm1"] = {"policy": policy, "pairs": resolve_pairs(plans, delta, policy)}
    from l2f_sim.analysis_plot import plot_run

    plot_run(out / "flight.png", out / "bag", delta)
    report["figures"] = ["flight.png"]
    report_path.write_text(json.dumps(report, indent=2, default=str))

    metrics = report["metrics"]
    pairs = report["offline_algorithm1"]["pairs"]
    flown_min = min(p["min_separation_m"] for p in metrics["pairs"])
    events = metrics.get("event_counts", {})
    print(f"--- L2F demo summary (layout {args.layout}: {LAYOUTS[args.layout]}) ---")
    print(
        f"missions: rho of the plans {[round(v['rho_plan'], 3) for v in metrics['vehicles']]} m"
        f"; robustness on the flown trajectories "
        f"{[round(v['rho_flown'], 3) for v in metrics['vehicles']]} m"
    )
    print(
        f"conflicting pairs in the independent plans: {len(pairs)}; offline Algorithm 1 "
        f"({policy}) separates {sum(p['separated'] for p in pairs)} of them"
    )
    print(
        f"closed loop over DDS: conflicts detected {events.get('conflict_detected', 0)}, "
        f"resolved {events.get('resolved', 0)}, failed {events.get('resolution_failed', 0)}, "
        f"fallbacks {events.get('fallback_policy', 0)}"
    )
    print(
        f"flown minimum pairwise separation {flown_min:.3f} m vs delta {delta} m "
        f"({'met' if flown_min >= delta else 'VIOLATED'}); collisions "
        f"{events.get('collision', 0)}; run outcome: {report['outcome']}"
    )
    lat = metrics.get("resolution_latency_s") or {}
    own = metrics.get("resolution_latency_after_hold_s") or {}
    cycles = metrics.get("missed_cycles") or {}
    missed = sum(c["missed"] for c in cycles.values())
    total = sum(c["cycles"] for c in cycles.values())
    print(
        "cycle latency (conflict revealed -> revision adopted, wall clock): "
        + (
            f"p50 {lat['p50'] * 1e3:.1f} ms, p99 {lat['p99'] * 1e3:.1f} ms over "
            f"{lat['count']} exchanges"
            + (
                f" (p99 {own['p99'] * 1e3:.1f} ms from each UAS' own check, without the "
                "wait behind the other UAS of its host)"
                if own
                else ""
            )
            if lat
            else "no exchange completed"
        )
        + (
            f"; longest conflict (its exchanges, retries included) {dur['max'] * 1e3:.1f} ms"
            if (dur := metrics.get("conflict_duration_s"))
            else ""
        )
        + f"; 10 Hz setpoint cycles missed: {missed} of {total}"
    )
    if "process_cpu" in report:
        from l2f_sim.sim_cli import format_process_cpu

        print(format_process_cpu(report["process_cpu"]))
    print(out)
    return 0 if code == 0 else code
