"""Benchmark of the pairwise protocol (Algorithm 1 over messages): latency and multi-UAS.

Measures

* ``core``: in-process, zero-latency fleets of two :class:`ProtocolAgent` s on head-on /
  crossing pairs with random geometry: wall time of the low UAS' cycle that starts an
  exchange, from its start (the peer's look-ahead already received) through the
  decisions (greedy, in process), CA-MPC_1, the high's checks and CA-MPC_2, the
  adoption and the revised setpoint; plus the separation rate of what was flown.
* ``multi``: n UAS crossing one point at once (n = 2..5), greedy decisions (and MILP
  decisions with ``--milp-multi``): rate of runs whose every pair stayed >= delta apart,
  exchanges, rejections (busy / stale) and runtime.
* ``scenario`` (with ``--scenario NAME [--set key=value]``): a shipped scenario's plans
  (planned here, as ``./l2f sim`` plans them) flown in process by the protocol agents with
  the scenario's deconfliction settings (``smooth_inputs`` included: the CA-MPC the nodes
  build, not the paper's LP unless the scenario says so): perfect tracking and no CPU
  limit, so what fails
  is the protocol; each of ``--seeds`` runs draws the agents' cycle phases and a message
  latency of 10-20 ms. Rate of runs whose every pair stayed >= delta apart between
  samples, and the minimum separations.
* ``dds`` (with ``--dds``, needs the built workspace: ``source <(./l2f env)``): the real
  node processes (planner, broadcast, ca_mpc per UAS, the conflict-resolution service)
  on two UAS shuttling head-on; per exchange, the low's time from the reception of the
  peer look-ahead that showed the conflict, and from its cycle start, to the adoption
  of the revised trajectory (the revised setpoint is then ready), read from the
  ``resolved`` events.

Target (issue "The onboard deconfliction node graph over DDS"): look-ahead received ->
revised setpoint p99 < 50 ms.

Usage::

    python benchmarks/bench_protocol.py [--pairs 100] [--seeds 10] [--dds] [--out FILE]
        [--scenario circle_swap --set n=16 [--scenario-only] [--candidate-scoring lp|flown]
         [--avoid-others N] [--candidate-search K] [--others-weight-low W] [--others-weight-high W]
         [--others-rule nearest|violated] [--adopt-when-clear on|off]
         [--search-alone-first on|off] [--first-seed K]]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import sys
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("l2f_core", "l2f_deconflict", "l2f_planner", "l2f_sim"):
    sys.path.insert(0, str(ROOT / "ros2_ws" / "src" / pkg))

from l2f_core.min_jerk import rest_to_rest  # noqa: E402
from l2f_deconflict.campc import CampcConfig  # noqa: E402
from l2f_deconflict.protocol import (  # noqa: E402
    CANDIDATE_SCORINGS,
    OTHERS_RULES,
    EventCode,
    ProtocolConfig,
)
from l2f_deconflict.protocol.fleet_sim import FleetSimConfig, PlanSpec, converging_fleet, run_fleet  # noqa: E402

TARGETS = {"lookahead_to_setpoint_p99_ms": 50.0}
DT = 0.1
DELTA = 0.1


def _stats(values_s) -> dict:
    v = np.asarray(values_s, dtype=float) * 1e3
    if v.size == 0:
        return {"n": 0}
    return {
        "n": int(v.size),
        "p50_ms": float(np.percentile(v, 50)),
        "p99_ms": float(np.percentile(v, 99)),
        "max_ms": float(v.max()),
        "mean_ms": float(v.mean()),
    }


def random_pair(rng) -> dict[int, PlanSpec]:
    """Two UAS crossing at a random angle, random offsets, tubes and start times.

    The angle between the two paths is 0-120 deg from head-on (wider angles are
    near-parallel flights that start already in conflict, where no exchange can help).
    """
    angle = rng.uniform(0.0, 2.0 * np.pi / 3.0)
    length = rng.uniform(1.5, 3.0)
    dur = float(np.round(rng.uniform(4.0, 7.0), 1))
    c = np.array([0.0, 0.0, 1.0])
    d1 = np.array([1.0, 0.0, 0.0])
    d2 = np.array([-np.cos(angle), np.sin(angle), 0.0])
    off = np.r_[rng.uniform(-0.04, 0.04, 2), rng.uniform(-0.03, 0.03)]
    plans = {}
    for uid, d, o in ((1, d1, np.zeros(3)), (2, d2, off)):
        p, v = rest_to_rest(c - d * length / 2 + o, c + d * length / 2 + o, dur, DT)
        rho = rng.uniform(0.05, 0.1)
        plans[uid] = PlanSpec(2.0 + rng.uniform(0, 0.1), DT, np.hstack([p, v]), rho, uid)
    return plans


def _min_pair(run, ids, between_samples: bool = False) -> float:
    return min(run.pair_min_separation(a, b, between_samples) for a in ids for b in ids if a < b)


def bench_core(pairs: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    base = ProtocolConfig(uas_id=1, priority=1, delta=DELTA)
    wall, cycles, seps, counts = [], [], [], Counter()
    for _ in range(pairs):
        plans = random_pair(rng)
        dur = max(s.states.shape[0] for s in plans.values()) * DT + 3.0
        run = run_fleet(plans, base, FleetSimConfig(duration_s=dur))
        wall += run.exchange_wall_s
        cycles += run.cycle_wall_s
        seps.append(_min_pair(run, (1, 2)))
        counts.update(e.code.value for _, _, e in run.events)
    seps = np.array(seps)
    return {
        "pairs": pairs,
        "exchange_cycle": _stats(wall),
        "any_cycle": _stats(cycles),
        "separated_rate": float(np.mean(seps >= DELTA)),
        "min_separation_p5_m": float(np.percentile(seps, 5)),
        "events": dict(sorted(counts.items())),
    }


def _campc_config(settings: dict) -> CampcConfig | None:
    """The CA-MPC settings the nodes build from a scenario's deconfliction settings.

    Pops their CA-MPC keys (``smooth_inputs``, ``input_rate_weight``); None: the paper's LP.
    """
    smooth = settings.pop("smooth_inputs", False)
    rate = settings.pop("input_rate_weight", 0.0)
    return CampcConfig.smooth(input_rate_weight=rate) if smooth else None


def bench_multi(ns, seeds: int, policy: str, settings: dict | None = None, rho=None) -> dict:
    """Fleets of n UAS crossing one point.

    ``settings``: ProtocolConfig fields and the CA-MPC keys of :func:`_campc_config` (with
    ``segment_separation`` the separation is measured between samples too); ``rho``:
    every tube (default the fleet's 0.06 + 0.01 i).
    """
    settings = dict(settings or {})
    campc = _campc_config(settings)
    base = ProtocolConfig(uas_id=1, priority=1, delta=DELTA, **settings)
    between = base.segment_separation
    out = {}
    for n in ns:
        ok, seps, runtimes, counts = [], [], [], Counter()
        for seed in range(seeds):
            t = time.perf_counter()
            plans = converging_fleet(n, seed)
            if rho is not None:
                plans = {u: replace(p, rho=rho) for u, p in plans.items()}
            run = run_fleet(plans, base, FleetSimConfig(duration_s=10.0, policy=policy), campc)
            runtimes.append(time.perf_counter() - t)
            m = _min_pair(run, range(1, n + 1), between)
            seps.append(m)
            ok.append(m >= DELTA)
            counts.update(e.code.value for _, _, e in run.events)
        out[str(n)] = {
            "runs": seeds,
            "all_pairs_separated_rate": float(np.mean(ok)),
            "min_separation_m": [round(float(s), 5) for s in seps],
            "exchanges_per_run": counts[EventCode.PROPOSAL_SENT.value] / seeds,
            "busy_or_stale_rejections_per_run": (
                counts[EventCode.STALE.value] + counts["exchange_rejected"]
            )
            / seeds,
            "resolution_failed_per_run": counts[EventCode.RESOLUTION_FAILED.value] / seeds,
            "runtime_s_p50": float(np.median(runtimes)),
        }
    return out


def bench_scenario(
    name: str,
    overrides: list[str],
    seeds: int,
    workdir: Path,
    replace_settings: dict | None = None,
    first_seed: int = 0,
) -> dict:
    """A shipped scenario's plans flown in process (module docstring, ``scenario``).

    ``replace_settings``: ProtocolConfig fields (``terminal_margin``, ``avoid_others``,
    ``candidate_scoring``, ``others_weight_high``, ...) that replace the scenario's. Seeds
    ``first_seed`` .. ``first_seed + seeds - 1``. The agents warm
    their CA-MPCs up first, as the nodes do. Per run also the LP solves per proposal and
    the protocol's CPU time in flight (process time, one process: every agent's conflict
    checks and CA-MPCs).
    """
    import itertools

    from l2f_sim.scenario import load_scenario, parse_override
    from l2f_sim.sim_cli import plan_scenario

    sc = load_scenario(name, dict(parse_override(o) for o in overrides))
    workdir.mkdir(parents=True, exist_ok=True)
    plan_scenario(sc, workdir)
    with np.load(workdir / "plan.npz") as z:
        ids = [int(u) for u in z["uas_ids"]]
        plans = {
            u: PlanSpec(
                sc.timing.start_delay_s,
                float(z["dt"]),
                np.hstack([z["positions"][i], z["velocities"][i]]),
                float(z["rho"][i]),
                u,
            )
            for i, u in enumerate(ids)
        }
    settings = sc.deconfliction.ca_mpc_parameters()
    campc = _campc_config(settings)
    settings.update(replace_settings or {})
    base = ProtocolConfig(uas_id=1, priority=1, delta=sc.delta, **settings)
    n_states = plans[ids[0]].states.shape[0]
    duration = sc.timing.start_delay_s + n_states * DT + 1.0
    seps, counts, cpu = [], Counter(), []
    for seed in range(first_seed, first_seed + seeds):
        rng = np.random.default_rng(seed)
        sim = FleetSimConfig(
            duration_s=duration,
            phases={u: float(rng.uniform(0.0, DT)) for u in ids},
            latency_s=float(0.01 + 0.01 * rng.uniform()),
            policy=sc.deconfliction.policy,
            warm_up=True,
        )
        run = run_fleet(plans, base, sim, campc)
        cpu.append(run.flight_cpu_s)
        seps.append(
            min(run.pair_min_separation(a, b, True) for a, b in itertools.combinations(ids, 2))
        )
        counts.update(e.code.value for _, _, e in run.events)
        for agent in run.agents.values():
            counts["lp_solves"] += agent.stats["lp_solves"]
            counts["adopted_when_clear"] += agent.stats["adopted_when_clear"]
    return {
        "scenario": name,
        "overrides": overrides,
        "uas": len(ids),
        "plan_states": n_states,
        "settings": {**settings, "smooth_inputs": campc is not None},
        "policy": sc.deconfliction.policy,
        "runs": seeds,
        "first_seed": first_seed,
        "separated_rate": float(np.mean([s >= sc.delta for s in seps])),
        "cpu_s_per_run": round(float(np.mean(cpu)), 2),
        "lp_solves_per_proposal": round(
            counts["lp_solves"] / max(1, counts[EventCode.PROPOSAL_SENT.value]), 2
        ),
        # With adopt_when_clear an exchange may end in an adoption without a proposal.
        "lp_solves_per_exchange": round(
            counts["lp_solves"]
            / max(1, counts[EventCode.PROPOSAL_SENT.value] + counts["adopted_when_clear"]),
            2,
        ),
        "min_separation_m": [round(float(s), 4) for s in seps],
        "events_per_run": {k: v / seeds for k, v in sorted(counts.items())},
    }


def _shuttle_plan(path: Path, legs: int, leg_s: float, rho=(0.06, 0.07)) -> None:
    """Two UAS shuttling head-on between x = 0 and x = 2 m: a conflict every leg."""
    rows = []
    for uid, (a, b) in ((1, (0.0, 2.0)), (2, (2.0, 0.0))):
        ps, vs = [], []
        for leg in range(legs):
            s, e = (a, b) if leg % 2 == 0 else (b, a)
            y = 0.01 if uid == 1 else -0.01  # 2 cm apart laterally: a conflict every leg
            p, v = rest_to_rest([s, y, 1.0], [e, y, 1.0], leg_s, DT)
            ps.append(p if leg == 0 else p[1:])
            vs.append(v if leg == 0 else v[1:])
        rows.append((np.vstack(ps), np.vstack(vs)))
    np.savez(
        path,
        dt=np.float64(DT),
        uas_ids=np.array([1, 2], dtype=np.int64),
        positions=np.stack([r[0] for r in rows]),
        velocities=np.stack([r[1] for r in rows]),
        rho=np.array(rho, dtype=float),
        plan_time_s=np.zeros(2),
    )


def bench_dds(legs: int, leg_s: float, workdir: Path, ca_mpc: dict | None = None) -> dict:
    import rclpy
    from l2f_interfaces.msg import Event
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from l2f_core.ros.qos import PROTOCOL_QOS
    from l2f_sim.fleet import FleetConfig, fleet_node_specs
    from l2f_sim.launcher import NodeSpec, ProcessGroup

    workdir.mkdir(parents=True, exist_ok=True)
    plan = workdir / "shuttle.npz"
    # The shipped settings shrink the tubes and widen delta: tubes of the shipped missions.
    _shuttle_plan(plan, legs, leg_s, (0.06, 0.07) if not ca_mpc else (0.19, 0.19))
    domain = 201 + os.getpid() % 30
    env = dict(
        os.environ,
        ROS_DOMAIN_ID=str(domain),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        PYTHONUNBUFFERED="1",
    )
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    specs = [
        s
        for s in fleet_node_specs(
            str(plan), [1, 2], FleetConfig(policy="greedy", delta=DELTA, start_delay_s=6.0)
        )
        if s.executable != "ca_mpc_node"
    ]
    for uas in (1, 2):
        specs.append(
            NodeSpec(
                "l2f_deconflict",
                "ca_mpc_node",
                f"/uas_{uas}",
                {"uas_id": uas, "delta": DELTA, **(ca_mpc or {})},
            )
        )
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    events = []
    node = Node("bench_protocol_probe", context=context)
    node.create_subscription(Event, "/l2f/events", events.append, PROTOCOL_QOS)
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    total = 6.0 + legs * leg_s + 1.0
    try:
        with ProcessGroup(env=env, log_dir=workdir / "logs") as group:
            for s in specs:
                group.start(s)
            deadline = time.monotonic() + total + 8.0
            while time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.05)
            exited = group.check()
    finally:
        node.destroy_node()
        context.try_shutdown()
    pat = re.compile(r"latency_s=([0-9.]+) from_lookahead_s=([0-9.]+)")
    from_cycle, from_la = [], []
    for e in events:
        m = pat.search(e.detail) if e.code == "resolved" else None
        if m:
            from_cycle.append(float(m.group(1)))
            from_la.append(float(m.group(2)))
    counts = Counter(e.code for e in events)
    wall = [e.value for e in events if e.code == "resolution_latency"]
    return {
        "legs": legs,
        "leg_s": leg_s,
        "ca_mpc_parameters": ca_mpc or {},
        "exited": exited,
        "lookahead_to_adoption_wall": _stats(wall),
        "lookahead_to_setpoint": _stats(from_la),
        "cycle_to_setpoint": _stats(from_cycle),
        "events": dict(sorted(counts.items())),
    }


def main(argv=None) -> int:
    """Run the benchmark, print a table, write JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=100, help="random pairs of the core bench")
    ap.add_argument("--seeds", type=int, default=10, help="runs per fleet size (multi)")
    ap.add_argument("--sizes", default="2,3,4,5", help="fleet sizes of the multi bench")
    ap.add_argument("--milp-multi", action="store_true", help="also MILP decisions (slow)")
    ap.add_argument("--dds", action="store_true", help="also the node processes over DDS")
    ap.add_argument("--legs", type=int, default=8, help="head-on legs of the DDS run")
    ap.add_argument(
        "--scenario-settings",
        default="",
        help="DDS run with a scenario's CA-MPC settings (e.g. headon_2uas); default: paper",
    )
    ap.add_argument("--dds-only", action="store_true", help="skip the in-process benches")
    ap.add_argument(
        "--multi-shipped",
        action="store_true",
        help="also the multi bench with the shipped scenario settings (tubes 0.19 m), "
        "with a terminal margin of 0.05 m, without the candidate search, and without it and "
        "avoid_others",
    )
    ap.add_argument(
        "--scenario",
        default="",
        help="also fly this shipped scenario's plans in process (e.g. circle_swap)",
    )
    ap.add_argument(
        "--set", action="append", default=[], help="scenario override key=value (n=16)"
    )
    ap.add_argument("--scenario-only", action="store_true", help="only the --scenario bench")
    ap.add_argument(
        "--terminal-margin",
        type=float,
        default=None,
        help="--scenario bench: this terminal margin instead of the scenario's [m]",
    )
    ap.add_argument(
        "--avoid-others",
        type=int,
        default=None,
        help="--scenario bench: this avoid_others instead of the scenario's",
    )
    ap.add_argument(
        "--candidate-search",
        type=int,
        default=None,
        help="--scenario bench: this candidate_search instead of the scenario's",
    )
    ap.add_argument(
        "--candidate-scoring",
        choices=CANDIDATE_SCORINGS,
        default=None,
        help="--scenario bench: this candidate_scoring instead of the scenario's",
    )
    for side in ("low", "high"):
        ap.add_argument(
            f"--others-weight-{side}",
            type=float,
            default=None,
            help=f"--scenario bench: this others_weight_{side} instead of the default",
        )
    ap.add_argument(
        "--others-rule",
        choices=OTHERS_RULES,
        default=None,
        help="--scenario bench: this others_rule instead of the scenario's",
    )
    for switch in ("adopt_when_clear", "search_alone_first"):
        ap.add_argument(
            f"--{switch.replace('_', '-')}",
            choices=("on", "off"),
            default=None,
            help=f"--scenario bench: this {switch} instead of the scenario's",
        )
    ap.add_argument("--first-seed", type=int, default=0, help="--scenario bench: seeds start here")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="runs/bench/bench_protocol.json")
    args = ap.parse_args(argv)

    result = {
        "machine": platform.platform(),
        "python": platform.python_version(),
        "targets": TARGETS,
        "argv": sys.argv[1:] if argv is None else argv,
    }
    t = time.perf_counter()
    if args.scenario_only:
        args.dds_only = False
    if not (args.dds_only or args.scenario_only):
        result["core"] = bench_core(args.pairs, args.seed)
        sizes = [int(s) for s in args.sizes.split(",")]
        result["multi_greedy"] = bench_multi(sizes, args.seeds, "greedy")
        if args.milp_multi:
            result["multi_milp"] = bench_multi(sizes, min(args.seeds, 4), "milp")
        if args.multi_shipped:
            from l2f_sim.scenario import load_scenario

            shipped = load_scenario("circle_swap").deconfliction.ca_mpc_parameters()
            result["multi_shipped"] = bench_multi(sizes, args.seeds, "greedy", shipped, 0.19)
            # The further peers' slacks as heavy as the pair's in CA-MPC_2 too (for comparison).
            result["multi_shipped_equal_weights"] = bench_multi(
                sizes, args.seeds, "greedy", {**shipped, "others_weight_high": 1.0}, 0.19
            )
            result["multi_shipped_terminal"] = bench_multi(
                sizes, args.seeds, "greedy", {**shipped, "terminal_margin": 0.05}, 0.19
            )
            result["multi_shipped_no_search"] = bench_multi(
                sizes, args.seeds, "greedy", {**shipped, "candidate_search": 0}, 0.19
            )
            result["multi_shipped_pairwise"] = bench_multi(
                sizes,
                args.seeds,
                "greedy",
                {**shipped, "avoid_others": 0, "candidate_search": 0},
                0.19,
            )
    if args.scenario:
        result["scenario"] = bench_scenario(
            args.scenario,
            args.set,
            args.seeds,
            ROOT / "runs" / "bench" / "protocol_scenario",
            {
                k: v
                for k in (
                    "terminal_margin",
                    "avoid_others",
                    "candidate_search",
                    "candidate_scoring",
                    "others_weight_low",
                    "others_weight_high",
                    "others_rule",
                )
                if (v := getattr(args, k)) is not None
            }
            | {
                k: v == "on"
                for k in ("adopt_when_clear", "search_alone_first")
                if (v := getattr(args, k)) is not None
            },
            args.first_seed,
        )
    if (args.dds or args.dds_only) and not args.scenario_only:
        ca_mpc = None
        if args.scenario_settings:
            from l2f_sim.scenario import load_scenario

            ca_mpc = load_scenario(args.scenario_settings).deconfliction.ca_mpc_parameters()
        result["dds"] = bench_dds(args.legs, 3.0, ROOT / "runs" / "bench" / "protocol_dds", ca_mpc)
    result["wall_s"] = time.perf_counter() - t

    core = result.get("core")
    if core is not None:
        print(
            f"core ({core['pairs']} pairs, in process): exchange cycle "
            f"p50 {core['exchange_cycle'].get('p50_ms', float('nan')):.2f} ms, "
            f"p99 {core['exchange_cycle'].get('p99_ms', float('nan')):.2f} ms "
            f"(n {core['exchange_cycle']['n']}); separated {core['separated_rate']:.3f}"
        )
    print(f"{'fleet':>24} {'n':>3} {'all sep':>8} {'exch/run':>9} {'rej/run':>8} {'runtime':>8}")
    multi = (
        "multi_greedy",
        "multi_milp",
        "multi_shipped",
        "multi_shipped_equal_weights",
        "multi_shipped_terminal",
        "multi_shipped_no_search",
    )
    for key in (*multi, "multi_shipped_pairwise"):
        for n, r in result.get(key, {}).items():
            print(
                f"{key:>24} {n:>3} {r['all_pairs_separated_rate']:>8.2f} "
                f"{r['exchanges_per_run']:>9.1f} {r['busy_or_stale_rejections_per_run']:>8.1f}"
                f" {r['runtime_s_p50']:>7.2f}s"
            )
    if "scenario" in result:
        r = result["scenario"]
        print(
            f"scenario {r['scenario']} {' '.join(r['overrides'])} ({r['uas']} UAS, in process): "
            f"separated in {r['separated_rate'] * r['runs']:.0f}/{r['runs']} runs, "
            f"min separation {r['min_separation_m']} m; "
            f"{r['events_per_run'].get('proposal_sent', 0):.1f} proposals a run, "
            f"{r['lp_solves_per_proposal']:.2f} LP solves a proposal, "
            f"protocol CPU {r['cpu_s_per_run']:.2f} s a run"
        )
    if "dds" in result:
        d = result["dds"]
        for k in ("lookahead_to_setpoint", "cycle_to_setpoint", "lookahead_to_adoption_wall"):
            s = d[k]
            print(
                f"dds {k}: n {s['n']} p50 {s.get('p50_ms', float('nan')):.1f} ms "
                f"p99 {s.get('p99_ms', float('nan')):.1f} ms"
            )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
