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
import dataclasses
import difflib
import json
import os
import re
import shutil
import signal
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import yaml

from l2f_sim.fleet import BROADCAST_KEYS
from l2f_sim.rviz_config import write_rviz_config
from l2f_sim.scenario import (
    OTHERS_RULES,
    POLICIES,
    SCORINGS,
    Deconfliction,
    Scenario,
    load_scenario,
    parse_override,
)

EXIT_OK, EXIT_STOPPED, EXIT_INPUT = 0, 1, 2


class _TerminatedError(Exception):
    """SIGTERM turned into an exception, so the clean-up of a Ctrl-C also runs for it."""


_CA_MPC_ENTRIES = ("/**", "/**/ca_mpc", "/*/ca_mpc", "ca_mpc")
"""Entries of a parameter file that apply to every UAS' CA-MPC node (``/uas_<id>/ca_mpc``)."""
_VEHICLE_ENTRY = re.compile(r"^/?uas_([0-9]+)/ca_mpc$")
"""An entry for one UAS' CA-MPC node: ``/uas_<id>/ca_mpc`` (or without the leading slash)."""
RUN_OWNED = ("uas_id", "delta", "policy", "fleet_size", "use_sim_time", "horizon_steps", "dt")
"""CA-MPC parameters a run sets itself (from the scenario and the fleet): a file's are left out."""


def read_ca_mpc_parameters(path: Path) -> tuple[dict, dict[int, dict]]:
    """(every UAS' CA-MPC parameters, UAS id -> its own over them) of a ROS 2 parameter file.

    For ``--ca-mpc-params``. The entries that name every UAS' CA-MPC node (``/**``,
    ``/**/ca_mpc``, ``/*/ca_mpc``, ``ca_mpc``) or one of them (``/uas_<id>/ca_mpc``) are
    applied as rcl applies them to a node: in the file's order, a later entry over an
    earlier one (so an id's entry listed before a ``/**`` loses the keys both set). Keys of
    :data:`RUN_OWNED` are left out. Raises ``ValueError`` naming the file and entry when it
    cannot be read or holds no such entry.
    """
    from l2f_deconflict.nodes.ca_mpc_node import PARAMETERS, RCLPY_PARAMETERS

    try:
        doc = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"--ca-mpc-params {path}: {exc}") from None
    if not isinstance(doc, dict):
        raise ValueError(f"--ca-mpc-params {path}: must be a mapping of node names")
    entries: list[tuple[int | None, dict]] = []  # (UAS id or None: every UAS, parameters)
    for node, entry in doc.items():
        one = _VEHICLE_ENTRY.match(str(node))
        if node not in _CA_MPC_ENTRIES and one is None:
            continue
        values = entry.get("ros__parameters") if isinstance(entry, dict) else None
        if not isinstance(values, dict):
            raise ValueError(f"--ca-mpc-params {path}: {node}: needs a ros__parameters mapping")
        for key, value in values.items():
            if isinstance(value, dict | list) or value is None:
                raise ValueError(
                    f"--ca-mpc-params {path}: {node}.{key}: must be a scalar, got {value!r}"
                )
            if isinstance(value, float) and not np.isfinite(value):
                raise ValueError(
                    f"--ca-mpc-params {path}: {node}.{key}: must be finite, got {value}"
                )
            if key not in PARAMETERS | RCLPY_PARAMETERS and key not in RUN_OWNED:
                near = difflib.get_close_matches(key, sorted(PARAMETERS), n=1)
                hint = f" (did you mean {near[0]}?)" if near else ""
                raise ValueError(
                    f"--ca-mpc-params {path}: {node}.{key}: not a parameter of the CA-MPC node"
                    f"{hint}"
                )
        kept = {k: v for k, v in values.items() if k not in RUN_OWNED}
        entries.append((int(one.group(1)) if one else None, kept))
    if not entries:
        known = ", ".join((*_CA_MPC_ENTRIES, "/uas_<id>/ca_mpc"))
        raise ValueError(f"--ca-mpc-params {path}: no entry for the CA-MPC node ({known})")

    def applied(uas: int | None) -> dict:
        params: dict = {}
        for target, values in entries:
            if target is None or target == uas:
                params.update(values)
        return params

    shared = applied(None)
    own = {}
    for uas in sorted({t for t, _ in entries if t is not None}):
        full = applied(uas)
        own[uas] = {k: v for k, v in full.items() if k not in shared or shared[k] != v}
    return shared, own


def _off_the_paper(params: dict) -> dict:
    """The keys of ``params`` that ``--paper-campc`` leaves: all but the improvements' switches.

    The switches are the scenario's ``deconfliction`` settings; the radio
    (:data:`l2f_sim.fleet.BROADCAST_KEYS`) stays, since a vehicle that hears its peers
    within 0.5 m only does so whatever it solves, and so do the node's other parameters
    (timeouts, rates) from ``--ca-mpc-params``.
    """
    switches = {f.name for f in dataclasses.fields(Deconfliction)} - set(BROADCAST_KEYS)
    return {k: v for k, v in params.items() if k not in switches}


def _ca_mpc_parameters(sc, args) -> dict:
    """CA-MPC node parameters of the run.

    The scenario's, then ``--ca-mpc-params``' (with ``--paper-campc`` the paper's over
    both, see :func:`_off_the_paper`), then the flags'.
    """
    params = sc.deconfliction.ca_mpc_parameters()
    if args.ca_mpc_params is not None:
        params.update(read_ca_mpc_parameters(args.ca_mpc_params)[0])
    if args.paper_campc:
        params = {**Deconfliction().ca_mpc_parameters(), **_off_the_paper(params)}
    for key in ("separation_margin", "tube_margin", "terminal_margin"):
        value = getattr(args, key)
        if value is not None:
            if not np.isfinite(value) or value < 0.0:
                raise ValueError(f"--{key.replace('_', '-')} must be >= 0, got {value}")
            params[key] = float(value)
    for key in ("avoid_others", "candidate_search"):
        value = getattr(args, key)
        if value is not None:
            if value < 0:
                raise ValueError(f"--{key.replace('_', '-')} must be >= 0, got {value}")
            params[key] = int(value)
    for key in (
        "smooth_inputs",
        "segment_separation",
        "adopt_when_clear",
        "search_alone_first",
        "decide_onboard",
    ):
        if getattr(args, key) is not None:
            params[key] = getattr(args, key) == "on"
    if args.candidate_scoring is not None:
        params["candidate_scoring"] = args.candidate_scoring
    for key in ("others_weight_low", "others_weight_high"):
        value = getattr(args, key)
        if value is not None:
            if not np.isfinite(value) or value <= 0.0:
                raise ValueError(f"--{key.replace('_', '-')} must be > 0, got {value}")
            params[key] = float(value)
    if args.others_rule is not None:
        params["others_rule"] = args.others_rule
    return params


def _vehicle_ca_mpc_parameters(sc, args) -> dict[int, dict]:
    """UAS id -> its own CA-MPC parameters.

    The scenario's, then ``--ca-mpc-params``' entries for it (``/uas_<id>/ca_mpc``); with
    ``--paper-campc`` only what :func:`_off_the_paper` leaves of them.
    """
    own = sc.vehicle_ca_mpc_parameters()
    if args.ca_mpc_params is not None:
        for uas, params in read_ca_mpc_parameters(args.ca_mpc_params)[1].items():
            if uas not in sc.uas_ids:
                raise ValueError(
                    f"--ca-mpc-params {args.ca_mpc_params}: /uas_{uas}/ca_mpc: uas {uas} is "
                    f"not in the scenario (has {sc.uas_ids})"
                )
            own[uas] = {**own.get(uas, {}), **params}
    if args.paper_campc:
        own = {u: _off_the_paper(p) for u, p in own.items()}
    return {u: p for u, p in own.items() if p}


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
    p.add_argument("--separation-margin", type=float, default=None, help="override [m]")
    p.add_argument("--tube-margin", type=float, default=None, help="override [m]")
    p.add_argument("--terminal-margin", type=float, default=None, help="override [m]")
    p.add_argument("--avoid-others", type=int, default=None, help="override (0: paper)")
    p.add_argument("--candidate-search", type=int, default=None, help="override (0: paper)")
    p.add_argument(
        "--candidate-scoring",
        choices=SCORINGS,
        default=None,
        help="override: the search scores with the paper's LP, or with the flown CA-MPC",
    )
    for side, solve in (("low", "CA-MPC_1"), ("high", "CA-MPC_2")):
        p.add_argument(
            f"--others-weight-{side}",
            type=float,
            default=None,
            help=f"override: weight of a further UAS' slack against the peer's in {solve}",
        )
    p.add_argument(
        "--others-rule",
        choices=OTHERS_RULES,
        default=None,
        help="override: the further UAS a CA-MPC keeps apart from, nearest or violated",
    )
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
    for flag, what in (
        ("smooth-inputs", "the CA-MPC's input objective"),
        ("segment-separation", "separation between samples"),
        ("adopt-when-clear", "adopting a zero-slack CA-MPC_1 revision without an answer"),
        ("search-alone-first", "the candidate search's screening for a CA-MPC_1 alone"),
        ("decide-onboard", "the policy run in each CA-MPC node instead of the service"),
    ):
        p.add_argument(f"--{flag}", choices=("on", "off"), default=None, help=f"override {what}")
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


def _default_out(name: str) -> Path:
    root = Path(os.environ.get("L2F_ROOT", Path.cwd()))
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    return root / "runs" / f"sim-{name}-{stamp}"


def plan_scenario(sc: Scenario, out: Path, seed: int = 0, starts: int | None = None) -> dict:
    """Plan file ``out/plan.npz`` and mission copy ``out/mission.yaml``; a summary."""
    from l2f_planner.plan_file import plan_mission_document, read_plan

    plan_path = out / "plan.npz"
    if sc.plan_path is not None:
        shutil.copyfile(sc.plan_path, plan_path)
        summary = {"source": str(sc.plan_path)}
    else:
        from l2f_planner.fleet import plan_independent
        from l2f_planner.fly_by_logic import PlannerConfig
        from l2f_planner.plan_file import plan_arrays, write_plan

        mission = sc.mission()
        doc = sc.mission_document_or_file()
        for u, v in zip(doc["uas"], sc.vehicles):  # the scenario's spawn states
            u["initial"] = {"position": list(v.position), "velocity": list(v.velocity)}
        (out / "mission.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
        config = PlannerConfig() if starts is None else PlannerConfig(n_starts=starts)
        plan = plan_independent(mission, config, seed=seed, workers=min(2, len(mission.uas)))
        write_plan(plan_path, plan_arrays(plan, mission.name, seed, doc))
        summary = {
            "source": "planned",
            "mission": mission.name,
            "statuses": [s.value for s in plan.statuses],
            "conflicts": [list(c) for c in plan.conflicts],
            "planned_min_separation_m": plan.min_separation_m,
            "wall_time_s": plan.wall_time_s,
        }
    pf = read_plan(plan_path)
    if sc.plan_path is not None and (doc := plan_mission_document(pf)) is not None:
        # The mission the plan file was made for: the flight's robustness.
        (out / "mission.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
        summary["mission"] = doc.get("name", sc.name)
    summary.update(
        uas_ids=pf.uas_ids.tolist(),
        rho_m=pf.rho.tolist(),
        dt=pf.dt,
        n_steps=int(pf.positions.shape[1] - 1),
    )
    return summary


def run_duration(sc: Scenario, plan: dict) -> float:
    """Simulated time of a run [s]: start delay, the plans' steps, settling."""
    return sc.timing.start_delay_s + plan["n_steps"] * plan["dt"] + sc.timing.settle_s


def simulator_params(
    sc: Scenario,
    duration_s: float,
    rtf: float,
    run_info: dict,
    wait_for_service: str = "",
    plan_subscribers: int = 0,
) -> dict:
    """The simulator node's parameters for a scenario (a ``--params-file`` mapping).

    ``wait_for_service``: a service the clock waits for at t=0 (empty: none).
    ``plan_subscribers``: the clock also waits until each UAS' plan topic has this many
    subscribers and as many of its nodes have reported that they hold the plan.
    """
    return {
        "/**": {
            "ros__parameters": {
                "vehicle_ids": [int(i) for i in sc.uas_ids],
                "initial_positions": [float(c) for v in sc.vehicles for c in v.position],
                "initial_yaws": [float(v.yaw) for v in sc.vehicles],
                "physics_hz": sc.rates.physics_hz,
                "control_hz": sc.rates.control_hz,
                "odom_rate_hz": sc.rates.odom_rate_hz,
                "clock_rate_hz": sc.rates.clock_rate_hz,
                "setpoint_hold": sc.rates.setpoint_hold,
                "estimate_jerk": sc.rates.estimate_jerk,
                "follow_intended": sc.rates.follow_intended,
                "track_intended": sc.rates.track_intended,
                "lateral_lead_s": (
                    -1.0 if sc.rates.lateral_lead_s is None else float(sc.rates.lateral_lead_s)
                ),
                "real_time_factor": float(rtf),
                "duration_s": float(duration_s),
                "wait_for_recorder": True,
                "wait_for_service": wait_for_service,
                "wait_plan_subscribers": int(plan_subscribers),
                "wait_plans_held": int(plan_subscribers),
                "run_info": json.dumps(run_info),
            }
        }
    }


def run(args) -> int:
    """The whole command (parsed arguments); returns the exit status."""
    try:
        overrides = dict(parse_override(s) for s in args.overrides)
        sc = load_scenario(args.scenario, overrides)
    except (OSError, ValueError) as exc:
        print(f"l2f sim: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    try:
        ca_mpc = _ca_mpc_parameters(sc, args)
        vehicle_ca_mpc = _vehicle_ca_mpc_parameters(sc, args)
    except ValueError as exc:
        print(f"l2f sim: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    bad = _bad_flag(args)
    if bad:
        print(f"l2f sim: error: {bad}", file=sys.stderr)
        return EXIT_INPUT
    out: Path = args.out if args.out is not None else _default_out(sc.name)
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


MILP_SECONDS = (0.086, 1.98)
"""The centralised MILP's time a conflict here, p50 and p99 [s] (README, Table 1)."""


def slow_policy(policy: str, ca_mpc: dict) -> list[str]:
    """A line when ``policy`` cannot answer within the CA-MPC nodes' ``service_timeout_s``."""
    from l2f_deconflict.nodes.ca_mpc_node import SERVICE_TIMEOUT_S

    timeout = float(ca_mpc.get("service_timeout_s", SERVICE_TIMEOUT_S))
    if policy != "milp" or ca_mpc.get("decide_onboard") or timeout >= MILP_SECONDS[1]:
        return []
    share = "most" if timeout < MILP_SECONDS[0] else "the slower"
    return [
        f"policy milp: the MILP takes {MILP_SECONDS[0]:g} s a conflict at the median and "
        f"{MILP_SECONDS[1]:g} s at p99 here, against the CA-MPC nodes' service_timeout_s "
        f"{timeout:g} s: {share} conflicts will be decided by the fallback policy (its "
        "fallback_policy events say which); a longer service_timeout_s (--ca-mpc-params) "
        "holds the 10 Hz cycle as long"
    ]


def thin_tubes(plan_path: Path, delta: float, ca_mpc: dict, by_vehicle: dict) -> list[str]:
    """One line per UAS whose tube is too thin for the paper's Assumption 1 (rho >= delta/2).

    Checked as the CA-MPCs solve it: within ``rho - tube_margin`` of the plan, apart by
    ``delta + separation_margin``. Below half of that, two UAS on opposite edges of their
    tubes can still be closer than the separation, so a conflict may have no solution;
    with ``rho <= tube_margin`` the UAS cannot move aside at all (``rho <= 0``: its own
    plan does not meet its mission).
    """
    from l2f_planner.plan_file import read_plan

    plan = read_plan(plan_path)
    lines = []
    for uas, rho in zip(plan.uas_ids.tolist(), plan.rho.tolist(), strict=True):
        params = {**ca_mpc, **by_vehicle.get(uas, {})}
        tube = rho - float(params.get("tube_margin", 0.0))
        apart = delta + float(params.get("separation_margin", 0.0))
        if tube >= apart / 2.0 - 1e-12:
            continue
        why = (
            "its plan does not meet its mission and its tube is empty"
            if rho <= 0.0
            else "it cannot move aside"
            if tube <= 0.0
            else "a conflict with it may have no solution inside the tubes"
        )
        lines.append(
            f"the plan of uas {uas} has rho {rho:.3f} m: its CA-MPCs keep within "
            f"{max(tube, 0.0):.3f} m of it, less than half the {apart:.3f} m they separate by "
            f"(the paper's Assumption 1): {why}"
        )
    return lines


def plan_beyond_bounds(plan_path: Path, ca_mpc: dict, by_vehicle: dict) -> list[str]:
    """One line per UAS whose plan goes beyond its CA-MPC's ``v_max`` or ``u_max``.

    Its revisions must stay in those bounds and in the plan's tube at once, so near such
    steps its CA-MPCs are infeasible and it keeps its intended trajectory (the vehicle
    itself may still fly the plan).
    """
    from l2f_core.model import DoubleIntegrator, plan_peaks
    from l2f_planner.plan_file import read_plan

    plan = read_plan(plan_path)
    default = DoubleIntegrator()
    speeds, accels = plan_peaks(plan.velocities, plan.dt)
    lines = []
    for uas, speed, accel in zip(plan.uas_ids.tolist(), speeds, accels, strict=True):
        params = {**ca_mpc, **by_vehicle.get(uas, {})}
        v_max = float(params.get("v_max", default.v_max.min()))
        u_max = float(params.get("u_max", default.u_max.min()))
        if speed > v_max + 1e-6 or accel > u_max + 1e-6:
            lines.append(
                f"the plan of uas {uas} reaches |v| {speed:.2f} m/s and |a| {accel:.2f} m/s^2 "
                f"per axis against its CA-MPC's v_max {v_max:g} and u_max {u_max:g}: where it "
                "does, no revision keeps both the bounds and the tube, so its CA-MPCs fail "
                "and its conflicts can go unresolved (set v_max / u_max with --ca-mpc-params)"
            )
    return lines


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


def run_info_of(sc: Scenario, out: Path, deconflict: bool, policy: str) -> dict:
    """What the simulator records in its ``sim_started`` event (the bag's own metadata)."""
    mission_file = out / "mission.yaml"
    return {
        "scenario": sc.name,
        "delta": sc.delta,
        "deconfliction": deconflict,
        "policy": policy,
        "uas_ids": sc.uas_ids,
        # the mission travels in the bag, so that the bag alone gives the metrics
        "mission": yaml.safe_load(mission_file.read_text()) if mission_file.exists() else None,
    }


def run_node_specs(
    sc: Scenario,
    out: Path,
    duration: float,
    rtf: float,
    deconflict: bool,
    policy: str,
    ca_mpc: dict,
    run_info: dict,
    conflict_detection: bool = True,
    compose: bool = False,
    uas_per_host: int = 1,
    visualization: bool = True,
    vehicle_ca_mpc: dict | None = None,
) -> list:
    """Every node of a planned scenario run (``out/plan.npz``): simulator first.

    Writes the simulator's parameter file ``out/params/simulator.yaml`` (and those of
    hosts of several UAS with settings of their own). Used by ``./l2f sim`` (processes)
    and by ``fleet.launch.py scenario:=...`` (launch). ``vehicle_ca_mpc``: UAS id -> its
    CA-MPC parameters over ``ca_mpc``; None: the scenario's vehicles' own settings.
    """
    from l2f_sim.fleet import RESOLVE_SERVICE, FleetConfig, fleet_node_specs, simulator_node_spec

    params_dir = out / "params"
    params_dir.mkdir(exist_ok=True)
    sim_params = params_dir / "simulator.yaml"
    # Without deconfliction nobody asks the service; with it, flying before the LSTM is
    # loaded would turn the first decisions into fallbacks.
    service = RESOLVE_SERVICE if deconflict and conflict_detection else ""
    # Each UAS' setpoint source (CA-MPC or plan follower) and, with conflict detection, its
    # broadcast node need the latched plan before t = 0 (the visualisation is optional).
    plans = 1 + int(conflict_detection)
    sim_params.write_text(
        yaml.safe_dump(simulator_params(sc, duration, rtf, run_info, service, plans))
    )
    config = FleetConfig(
        policy=policy,
        delta=sc.delta,
        start_delay_s=sc.timing.start_delay_s,
        deconfliction=deconflict,
        follow_plans=True,
        use_sim_time=True,
        conflict_detection=conflict_detection,
        ca_mpc_parameters=ca_mpc,
        vehicle_parameters=sc.vehicle_ca_mpc_parameters()
        if vehicle_ca_mpc is None
        else vehicle_ca_mpc,
        visualization=visualization,
        compose_uas=compose,
        uas_per_host=uas_per_host,
        mission_file=str(out / "mission.yaml") if (out / "mission.yaml").is_file() else "",
    )
    return [simulator_node_spec(str(sim_params))] + fleet_node_specs(
        str(out / "plan.npz"), sc.uas_ids, config, params_dir
    )


def fly(
    sc: Scenario,
    out: Path,
    duration: float,
    rtf: float,
    deconflict: bool,
    policy: str,
    ca_mpc: dict,
    vehicle_ca_mpc: dict,
    run_info: dict,
    args,
) -> dict:
    """Start the processes, record the bag, watch, stop; facts of the flight.

    ``ca_mpc``: every CA-MPC node's parameters; ``vehicle_ca_mpc``: UAS id -> its own.
    """
    import rclpy
    from l2f_interfaces.msg import Event
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from l2f_core.ros.qos import EVENTS_QOS
    from l2f_sim.fleet import CA_MPC, executable_installed
    from l2f_sim.launcher import ProcessGroup
    from l2f_sim.nodes.bag_recorder import BagRecorder, record_for
    from l2f_sim.process_cpu import CpuSampler

    specs = run_node_specs(
        sc,
        out,
        duration,
        rtf,
        deconflict,
        policy,
        ca_mpc,
        run_info,
        not args.no_conflict_detection,
        args.compose,
        args.uas_per_host,
        not args.no_viz,
        vehicle_ca_mpc,
    )
    ca_mpc_active = deconflict and executable_installed(*CA_MPC)
    if deconflict and not ca_mpc_active:
        print(
            "[l2f sim] warning: ca_mpc_node is not installed: the vehicles fly their plans",
            flush=True,
        )
    timeout = args.timeout
    if timeout is None:
        timeout = 60.0 + (duration / rtf if rtf > 0 else 10.0 * duration)
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"

    facts = {
        "nodes": [s.label for s in specs],
        "ca_mpc_active": ca_mpc_active,
        "node_exits": [],
        "pids": [],
    }
    previous = signal.signal(signal.SIGTERM, _raise_stop)
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    recorder = sampler = None
    flight: dict[str, float] = {}  # event code -> time.monotonic() of its reception
    group = ProcessGroup(env=env, log_dir=out / "logs")
    outcome, message = "stopped", ""
    try:
        recorder = BagRecorder(str(out / "bag"), context=context, discovery_period_s=0.2)
        # Single-threaded: with rclpy's events executor (5.2 s of this process' CPU in a
        # 24-UAS run against 9.0 s) one CI run recorded 15 odometry messages of a UAS where
        # 57-75 are recorded otherwise (README, session 11).
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(recorder)
        for spec in specs:
            group.start(spec)
        facts["pids"] = group.pids
        sampler = CpuSampler({**group.labelled_pids, RECORDER_LABEL: os.getpid()})

        def on_event(msg) -> None:
            if msg.code in ("sim_started", "sim_finished"):
                flight.setdefault(msg.code, time.monotonic())
                sampler.sample(force=True)

        recorder.create_subscription(Event, "/l2f/events", on_event, EVENTS_QOS)
        print(
            f"[l2f sim] {len(specs)} node processes started; flying {duration:.1f} s of "
            f"simulated time (real-time factor {rtf or 'max'}); logs in {out / 'logs'}",
            flush=True,
        )
        deadline = time.monotonic() + timeout
        lost: dict[str, int] = {}  # optional nodes that exited (the run goes on)
        facts["optional_exits"] = lost
        while True:
            record_for(executor, recorder, 0.05)
            sampler.sample()
            for label, code in group.check():
                if label not in lost and not group.required(label):
                    lost[label] = code
                    print(
                        f"[l2f sim] warning: {label} exited with code {code}; the run goes "
                        "on without it",
                        flush=True,
                    )
            exits = group.check(required_only=True)
            if exits:
                label, code = exits[0]
                if label == "simulator" and code == 0 and len(exits) == 1:
                    outcome, message = "completed", f"flew {duration:.1f} s of simulated time"
                    record_for(executor, recorder, 0.5)  # the last messages in flight
                else:
                    outcome = "node_exited"
                    message = (
                        f"node {label} exited with code {code} before the end; "
                        f"run stopped (see {out / 'logs' / (label.replace('/', '_'))}"
                        ".log)"
                    )
                facts["node_exits"] = [list(e) for e in exits]
                break
            if time.monotonic() > deadline:
                outcome, message = "timeout", f"not finished after {timeout:.0f} s wall time"
                break
    except (KeyboardInterrupt, _TerminatedError):
        outcome, message = "interrupted", "stopped by a signal (Ctrl-C / SIGTERM)"
    finally:
        if sampler is not None and "sim_started" in flight and "sim_finished" in flight:
            facts["process_cpu"] = _flight_cpu(
                sampler, flight["sim_started"], flight["sim_finished"]
            )
        group.stop()
        if recorder is not None:
            facts["topic_counts_recorded"] = recorder.counts
            recorder.destroy_node()
        context.try_shutdown()
        signal.signal(signal.SIGTERM, previous)
    facts["outcome"], facts["message"] = outcome, message
    facts["orphans"] = [pid for pid in facts["pids"] if _alive(pid)]
    return facts


RECORDER_LABEL = "l2f sim (recorder)"
"""The launcher's own process in ``process_cpu``: it records the bag."""


def _flight_cpu(sampler, started: float, finished: float) -> dict:
    """``process_cpu`` of the report: each process' CPU over the flight (wall clock)."""
    window = finished - started
    cpu = sampler.between(started, finished)
    return {
        "window_s": window,
        "cpu_s": cpu,
        "cores": {label: c / window for label, c in cpu.items()},
        "total_cores": sum(cpu.values()) / window,
    }


def format_process_cpu(process_cpu: dict, shown: int = 4) -> str:
    """One line: the cores the run's processes used over the flight, the busiest first."""
    cores = sorted(process_cpu["cores"].items(), key=lambda kv: -kv[1])
    busiest = ", ".join(f"{label} {c:.2f}" for label, c in cores[:shown])
    rest = f", {len(cores) - shown} more" if len(cores) > shown else ""
    return (
        f"CPU over the flight's {process_cpu['window_s']:.1f} s: "
        f"{process_cpu['total_cores']:.2f} of {os.cpu_count()} cores ({busiest}{rest})"
    )


def _raise_stop(signum, frame) -> None:
    raise _TerminatedError()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def main(argv: list[str] | None = None) -> int:
    """Run ``l2f sim``; returns the exit status (see the module docstring)."""
    return run(_parser().parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
