"""``l2f sim SCENARIO [--out DIR] [--no-deconfliction]``: fly a scenario closed loop.

1. Plan every UAS of the scenario's mission independently (the planner core, in this
   process) into ``DIR/plan.npz`` (the plan-file contract), or take the scenario's plan file.
2. Start, as separate processes with their namespaces (:class:`l2f_sim.launcher.ProcessGroup`),
   the simulator node (``DIR/params/simulator.yaml``) and the fleet of
   :func:`l2f_sim.fleet.fleet_node_specs`: the conflict-resolution service, and per UAS a
   planner, a trajectory-broadcast node and the CA-MPC node (deconfliction on, when
   installed) or a plan follower (off). Every node runs on the simulator's ``/clock``.
3. Record every ``/l2f``, ``/uas_`` and ``/clock`` topic into ``DIR/bag/`` (MCAP +
   metadata.yaml) while watching the processes: the run completes when the simulator
   reaches the end of the plans; a node that exits before stops the run, naming it; Ctrl-C
   stops it too. Every process is stopped (no orphans) and the bag closed in all cases.
4. Write ``DIR/report.json`` (:mod:`l2f_sim.analysis` on the bag, plus the run's facts) and
   print ``DIR`` on the last line. ``DIR/l2f.rviz`` (:mod:`l2f_sim.rviz_config`) shows the
   run in RViz 2, live or from ``./l2f bag replay DIR/bag``.

Exit status: 0 completed; 1 stopped early (a node exited, timeout, Ctrl-C) with the bag and
report still written; 2 invalid input (the message names the entry). Run as
``python -m l2f_sim.sim_cli``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from l2f_sim.flight import fly, format_process_cpu
from l2f_sim.preflight import plan_beyond_bounds, slow_policy, thin_tubes
from l2f_sim.run_parameters import (
    RUN_OWNED,
    add_ca_mpc_flags,
    read_ca_mpc_parameters,
    run_ca_mpc_parameters,
    vehicle_ca_mpc_parameters,
)
from l2f_sim.run_setup import (
    default_out,
    plan_scenario,
    run_duration,
    run_info_of,
    run_node_specs,
    simulator_params,
)
from l2f_sim.rviz_config import write_rviz_config
from l2f_sim.scenario import POLICIES, load_scenario, parse_override

__all__ = [
    "EXIT_INPUT",
    "EXIT_OK",
    "EXIT_STOPPED",
    "RUN_OWNED",
    "format_process_cpu",
    "main",
    "plan_beyond_bounds",
    "plan_scenario",
    "read_ca_mpc_parameters",
    "run",
    "run_duration",
    "run_info_of",
    "run_node_specs",
    "simulator_params",
    "slow_policy",
    "thin_tubes",
]

EXIT_OK, EXIT_STOPPED, EXIT_INPUT = 0, 1, 2

_ca_mpc_parameters = run_ca_mpc_parameters
_vehicle_ca_mpc_parameters = vehicle_ca_mpc_parameters


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="l2f sim", description=__doc__.splitlines()[0])
    p.add_argument("scenario", help="a shipped scenario name (headon_2uas, ...) or a path")
    p.add_argument("--out", type=Path, default=None, help="run directory (default runs/...)")
    p.add_argument(
        "--no-deconfliction",
        action="store_true",
        help="fly the plans unmodified (no CA-MPC nodes)",
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="K=V",
        help="scenario parameter, e.g. --set n=8 (repeatable)",
    )
    p.add_argument("--policy", default=None, help="conflict-resolution policy override")
    p.add_argument(
        "--paper-campc",
        action="store_true",
        help="the paper's CA-MPC: no tracking margins, no input objective (the scenario's "
        "off; its comm_range kept)",
    )
    p.add_argument(
        "--ca-mpc-params",
        type=Path,
        default=None,
        metavar="FILE",
        help="CA-MPC node parameters from a ROS 2 parameter file (e.g. l2f_deconflict's "
        "config/onboard.yaml) over the scenario's; the flags below override it",
    )
    add_ca_mpc_flags(p)
    p.add_argument(
        "--compose",
        action="store_true",
        help="one process per UAS (uas_host) instead of one per node",
    )
    p.add_argument(
        "--uas-per-host",
        type=int,
        default=1,
        metavar="K",
        help="with --compose: K UAS per process (one look-ahead and /clock subscription each)",
    )
    p.add_argument(
        "--real-time-factor",
        type=float,
        default=None,
        help="simulated s per wall s (0: as fast as possible); default: scenario",
    )
    p.add_argument("--seed", type=int, default=0, help="planner seed")
    p.add_argument("--starts", type=int, default=None, help="planner starts per UAS")
    p.add_argument(
        "--timeout",
        type=float,
        default=None,
        help="wall-clock limit of the run from the nodes' start, start-up included [s] "
        "(default: 60 s + the flight's duration at its real-time factor)",
    )
    p.add_argument(
        "--no-viz",
        action="store_true",
        help="leave out the visualisation node (it takes every odometry message: in a "
        "fleet of 16, about a quarter of a core)",
    )
    p.add_argument(
        "--no-conflict-detection",
        action="store_true",
        help="leave out the look-ahead broadcast and the resolution service",
    )
    return p


def run(args) -> int:
    """The whole command (parsed arguments); returns the exit status."""
    try:
        overrides = dict(parse_override(s) for s in args.overrides)
        sc = load_scenario(args.scenario, overrides)
    except (OSError, ValueError) as exc:
        print(f"l2f sim: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    try:
        ca_mpc = run_ca_mpc_parameters(sc, args)
        vehicle_ca_mpc = vehicle_ca_mpc_parameters(sc, args)
    except ValueError as exc:
        print(f"l2f sim: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    bad = _bad_flag(args)
    if bad:
        print(f"l2f sim: error: {bad}", file=sys.stderr)
        return EXIT_INPUT
    out: Path = args.out if args.out is not None else default_out(sc.name)
    if out.exists() and any(out.iterdir()):
        print(f"l2f sim: error: --out {out} exists and is not empty", file=sys.stderr)
        return EXIT_INPUT
    out.mkdir(parents=True, exist_ok=True)
    deconflict = sc.deconfliction.enabled and not args.no_deconfliction
    policy = args.policy or sc.deconfliction.policy
    rtf = sc.timing.real_time_factor if args.real_time_factor is None else args.real_time_factor
    t_start = time.perf_counter()
    print(
        f"[l2f sim] scenario {sc.name}: {len(sc.vehicles)} UAS, deconfliction "
        f"{'on (' + policy + ')' if deconflict else 'off'}"
        f"{', conflict detection off' if deconflict and args.no_conflict_detection else ''}; "
        f"{'reading the plan file' if sc.plan_path is not None else 'planning'} ...",
        flush=True,
    )
    try:
        plan = plan_scenario(sc, out, seed=args.seed, starts=args.starts)
    except KeyboardInterrupt:
        print("l2f sim: interrupted while planning (no node was started)", file=sys.stderr)
        return EXIT_STOPPED
    except ValueError as exc:
        print(f"l2f sim: error: planning {sc.name}: {exc}", file=sys.stderr)
        return EXIT_INPUT
    duration = run_duration(sc, plan)
    if deconflict:
        warnings = plan_beyond_bounds(out / "plan.npz", ca_mpc, vehicle_ca_mpc)
        warnings += thin_tubes(out / "plan.npz", sc.delta, ca_mpc, vehicle_ca_mpc)
        warnings += slow_policy(policy, ca_mpc)
        for line in warnings:
            print(f"[l2f sim] warning: {line}", flush=True)
    report: dict = {
        "scenario": sc.name,
        "scenario_file": str(sc.source),
        "parameters": sc.parameters,
        "delta_m": sc.delta,
        "deconfliction": {
            "requested": deconflict,
            "policy": policy,
            "ca_mpc": ca_mpc,  # every CA-MPC node's parameters over its defaults
            # UAS id -> its own over those
            "ca_mpc_by_vehicle": vehicle_ca_mpc,
        },
        "real_time_factor_requested": rtf,
        "sim_duration_s": duration,
        "plan": plan,
    }
    mission_file = out / "mission.yaml"
    write_rviz_config(out / "l2f.rviz", sc.uas_ids)  # rviz2 -d DIR/l2f.rviz
    run_info = run_info_of(sc, out, deconflict, policy)
    flight = fly(
        sc, out, duration, rtf, deconflict, policy, ca_mpc, vehicle_ca_mpc, run_info, args
    )
    report.update(flight)
    metrics = None
    try:
        from l2f_sim.analysis import analyze_bag, format_metrics

        metrics = analyze_bag(
            out / "bag", delta=sc.delta, mission=mission_file if mission_file.exists() else None
        )
        report["metrics"] = metrics.to_dict()
    except Exception as exc:  # noqa: BLE001 -- a broken bag is reported, not raised
        report["metrics_error"] = f"{type(exc).__name__}: {exc}"
    report["wall_time_s"] = time.perf_counter() - t_start
    (out / "report.json").write_text(json.dumps(report, indent=2, default=str))
    print(f"[l2f sim] {flight['outcome']}: {flight['message']}")
    if metrics is not None:
        print(format_metrics(metrics))
    else:
        print(f"[l2f sim] no metrics: {report['metrics_error']}")
    if "process_cpu" in flight:
        print(format_process_cpu(flight["process_cpu"]))
    print(out)
    return EXIT_OK if flight["outcome"] == "completed" else EXIT_STOPPED


def _bad_flag(args) -> str:
    """Why a flag is refused before anything is planned or started ("" if none is)."""
    if args.policy is not None and args.policy not in POLICIES:
        return f"--policy {args.policy!r}: unknown policy (known: {', '.join(POLICIES)})"
    if args.uas_per_host < 1:
        return f"--uas-per-host must be >= 1, got {args.uas_per_host}"
    if args.uas_per_host > 1 and not args.compose:
        return f"--uas-per-host {args.uas_per_host} hosts UAS in one process: add --compose"
    if args.timeout is not None and not (np.isfinite(args.timeout) and args.timeout > 0):
        return f"--timeout must be > 0 [s], got {args.timeout}"
    if args.real_time_factor is not None and not (
        np.isfinite(args.real_time_factor) and args.real_time_factor >= 0
    ):
        return f"--real-time-factor must be >= 0, got {args.real_time_factor}"
    return ""


def main(argv: list[str] | None = None) -> int:
    """Run ``l2f sim``; returns the exit status (see the module docstring)."""
    return run(_parser().parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
