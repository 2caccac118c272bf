"""``./l2f demo``: the paper's 4-UAS case study through every part of L2F that exists today.

1. Plan every UAS of the case-study mission independently (Fly-by-logic, ``./l2f plan``).
2. Find the conflicting pairs of those plans (Definition 1) and resolve each pair offline
   with Algorithm 1 (``--policy``), reporting separation, tubes and slack.
3. Run the ROS 2 node graph over real DDS: the conflict-resolution service, and per UAS a
   planner node and a trajectory-broadcast node; look-aheads, conflicts and decisions are
   recorded into a rosbag2 (MCAP) directory ``bag/``.
4. Fly the unmodified plans, then the trajectories after L2F, on PyBullet Crazyflies
   tracking them at 10 Hz, and measure the flown separation and collisions.

Not yet closed through DDS (the CA-MPC node and the simulator node arrive with the node
graph): step 2 runs in this process, and step 4 flies setpoints computed offline.
Writes ``report.json`` and PNG figures into the run directory and prints it last.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "ros2_ws" / "src" / "l2f_planner" / "missions" / "case_study_4uas.yaml"


def _parse(argv):
    parser = argparse.ArgumentParser(prog="./l2f demo", description=__doc__.splitlines()[0])
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / f"demo-{stamp}")
    parser.add_argument("--mission", type=Path, default=MISSION)
    parser.add_argument("--policy", default="greedy", help="Algorithm 1 pipeline")
    parser.add_argument("--graph-seconds", type=float, default=6.0,
                        help="how long the DDS node graph runs [s]")
    return parser.parse_args(argv)


def plan(mission: Path, out: Path) -> dict:
    """Independent Fly-by-logic plans of every UAS of ``mission`` (the plan-file contract)."""
    from l2f_planner import plan_cli

    code = plan_cli.main([str(mission), "--out", str(out / "plan.npz"),
                          "--plot", str(out / "plan.png")])
    if code != 0:
        raise RuntimeError(f"planning {mission} failed (exit {code})")
    with np.load(out / "plan.npz") as data:
        return {k: data[k] for k in data.files}


def resolve_pairs(plans: dict, delta: float, policy: str) -> list[dict]:
    """Algorithm 1 on every pair of plans in conflict; one summary per pair."""
    from l2f_deconflict.case import ConflictCase
    from l2f_deconflict.geometry import in_conflict, separation_inf
    from l2f_deconflict.model import DoubleIntegrator
    from l2f_deconflict.pipelines import make_pipeline

    dt = float(plans["dt"])
    model = DoubleIntegrator(dt=dt)
    pipeline = make_pipeline(policy, model, seed=0)
    states = np.concatenate([plans["positions"], plans["velocities"]], axis=-1)
    out = []
    for a, b in itertools.combinations(range(len(plans["uas_ids"])), 2):
        flown_a, flown_b = model.replay_plan(states[a]), model.replay_plan(states[b])
        if not in_conflict(flown_a[:, :3], flown_b[:, :3], delta):
            continue
        # Algorithm 1: the lower id yields (UAS 1 of the paper).
        case = ConflictCase(states[a], states[b], rho1=max(plans["rho"][a], 0.0),
                            rho2=max(plans["rho"][b], 0.0), delta=delta, dt=dt)
        res = pipeline.resolve(case)
        out.append({
            "uas": [int(plans["uas_ids"][a]), int(plans["uas_ids"][b])],
            "planned_min_separation_m": float(separation_inf(flown_a[:, :3],
                                                              flown_b[:, :3]).min()),
            "resolved_min_separation_m": float(separation_inf(res.x1[:, :3],
                                                               res.x2[:, :3]).min()),
            "separated": bool(res.separated),
            "status": res.status.name,
            "slack": [float(res.slack1), float(res.slack2)],
            "time_ms": 1e3 * float(res.time_s),
            "_resolution": res,
        })
    return out


def run_graph(plan_file: Path, uas_ids, bag_dir: Path, seconds: float, policy: str,
              delta: float, log_dir: Path) -> dict:
    """The node graph over DDS for ``seconds``, recorded into ``bag_dir``."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from l2f_sim.bag import l2f_typestore, read_bag
    from l2f_sim.fleet import FleetConfig, fleet_node_specs
    from l2f_sim.launcher import ProcessGroup
    from l2f_sim.nodes.bag_recorder import BagRecorder

    graph_policy = policy if policy in ("greedy", "random", "milp") else "greedy"
    specs = fleet_node_specs(str(plan_file), uas_ids,
                             FleetConfig(policy=graph_policy, delta=delta, start_delay_s=2.0))
    context = Context()
    rclpy.init(context=context)
    try:
        with ProcessGroup(log_dir=log_dir) as group:
            for spec in specs:
                group.start(spec)
            recorder = BagRecorder(str(bag_dir), context=context)
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(recorder)
            deadline = time.monotonic() + seconds
            while time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            died = group.check()
            recorder.destroy_node()
    finally:
        context.try_shutdown()
    events = [m.msg for m in read_bag(bag_dir, l2f_typestore(), ["/l2f/events"])]
    decisions = [e for e in events if e.code == "decisions"]
    return {
        "nodes": len(specs),
        "node_exits": died,
        "topics": recorder.counts,
        "conflict_events": sum(e.code == "conflict_detected" for e in events),
        "pairs_with_decisions": sorted({(e.uas_id, e.peer_id) for e in decisions}),
        "service_compute_ms_median": (
            1e3 * float(np.median([e.value for e in decisions])) if decisions else None
        ),
    }


def fly(positions: np.ndarray, velocities: np.ndarray, dt: float) -> tuple[np.ndarray, list]:
    """Fly position/velocity/acceleration setpoints at 1/dt Hz.

    Returns the flown positions per step, (U, K, 3) [m], and the collisions reported.
    """
    from l2f_sim.world import FleetWorld

    acc = np.gradient(velocities, dt, axis=1)
    flown = np.empty_like(positions)
    with FleetWorld(positions[:, 0]) as world:
        for k in range(positions.shape[1]):
            flown[:, k] = world.state().positions
            world.set_setpoints(positions[:, k], velocities[:, k], acc[:, k])
            world.step(dt)
        collisions = list(world.collisions)
    return flown, collisions


def _flown_summary(flown: np.ndarray, target: np.ndarray, collisions: list, ids) -> dict:
    from l2f_deconflict.geometry import separation_inf

    return {
        "tracking_error_max_m": float(np.abs(flown - target).max()),
        "collisions": len(collisions),
        "min_separation_m": {
            f"{ids[a]}-{ids[b]}": float(separation_inf(flown[a], flown[b]).min())
            for a, b in itertools.combinations(range(len(ids)), 2)
        },
    }


def _figure(path: Path, plans: dict, flown: np.ndarray, pair: dict | None, delta: float):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from l2f_deconflict.geometry import separation_inf

    dt = float(plans["dt"])
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4.5))
    for j, uas in enumerate(plans["uas_ids"]):
        ax0.plot(*plans["positions"][j][:, :2].T, "--", label=f"UAS {uas} plan")
        ax0.plot(*flown[j][:, :2].T, "-", lw=1)
    ax0.set(xlabel="x east [m]", ylabel="y north [m]",
            title="plans (dashed), flown after L2F (solid)")
    ax0.axis("equal")
    ax0.legend(fontsize=7)
    t = dt * np.arange(plans["positions"].shape[1])
    for a, b in itertools.combinations(range(len(plans["uas_ids"])), 2):
        ax1.plot(t, separation_inf(flown[a], flown[b]), lw=1,
                 label=f"{plans['uas_ids'][a]}-{plans['uas_ids'][b]} flown after L2F")
    if pair is not None:
        res = pair["_resolution"]
        ax1.plot(t[: res.x1.shape[0]], separation_inf(res.x1[:, :3], res.x2[:, :3]), "k:",
                 lw=2, label=f"{pair['uas'][0]}-{pair['uas'][1]} L2F model")
    ax1.axhline(delta, color="r", ls=":", label="delta")
    ax1.set(xlabel="t [s]", ylabel="inf-norm separation [m]", ylim=(0, 1.0))
    ax1.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    """Run the demo; the run directory is printed on the last line."""
    args = _parse(argv)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=False)
    delta = 0.1
    report: dict = {"mission": str(args.mission), "policy": args.policy, "delta_m": delta}
    t_start = time.perf_counter()

    plans = plan(args.mission, out)
    report["plans"] = {
        "uas_ids": plans["uas_ids"].tolist(),
        "rho_m": plans["rho"].tolist(),
        "plan_time_s": plans["plan_time_s"].tolist(),
        "assumption1_met": bool(np.all(plans["rho"] >= delta / 2)),
    }
    pairs = resolve_pairs(plans, delta, args.policy)
    report["conflicts"] = [{k: v for k, v in p.items() if not k.startswith("_")}
                           for p in pairs]

    report["graph"] = run_graph(out / "plan.npz", plans["uas_ids"].tolist(), out / "bag",
                                args.graph_seconds, args.policy, delta, out / "logs")

    dt = float(plans["dt"])
    ids = plans["uas_ids"].tolist()
    flown, hits = fly(plans["positions"], plans["velocities"], dt)
    report["flown_plans"] = _flown_summary(flown, plans["positions"], hits, ids)
    # Every UAS flies its revised trajectory from the pair it was resolved in (pairs are
    # resolved in order; a UAS in two pairs keeps the later revision).
    states = np.concatenate([plans["positions"], plans["velocities"]], axis=-1)
    for p in pairs:
        a, b = (ids.index(u) for u in p["uas"])
        states[a], states[b] = p["_resolution"].x1, p["_resolution"].x2
    flown_res, hits_res = fly(states[..., :3], states[..., 3:], dt)
    report["flown_resolved"] = _flown_summary(flown_res, states[..., :3], hits_res, ids)
    first = pairs[0] if pairs else None
    _figure(out / "separation.png", plans, flown_res, first, delta)
    report["wall_time_s"] = time.perf_counter() - t_start
    (out / "report.json").write_text(json.dumps(report, indent=2, default=str))

    print(f"plans: rho = {np.round(plans['rho'], 3).tolist()} m "
          f"(Assumption 1 rho >= delta/2: {report['plans']['assumption1_met']})")
    print(f"conflicting pairs of the independent plans: {len(pairs)}; "
          f"separated by Algorithm 1 ({args.policy}): {sum(p['separated'] for p in pairs)}")
    for p in pairs:
        print(f"  UAS {p['uas']}: min separation {p['planned_min_separation_m']:.3f} -> "
              f"{p['resolved_min_separation_m']:.3f} m (delta {delta}), {p['time_ms']:.1f} ms")
    g = report["graph"]
    print(f"DDS graph: {g['nodes']} node processes, {g['conflict_events']} conflict events, "
          f"decisions for pairs {g['pairs_with_decisions']}; bag: {out / 'bag'}")
    for key, what in (("flown_plans", "unmodified plans"), ("flown_resolved", "after L2F")):
        f = report[key]
        print(f"PyBullet, {what}: {f['collisions']} collisions, min separation "
              f"{min(f['min_separation_m'].values()):.3f} m, max tracking error "
              f"{100 * f['tracking_error_max_m']:.1f} cm")
    print(out)
    return 0
