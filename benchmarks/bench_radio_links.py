"""Benchmark of the protocol over lossy, late vehicle-to-vehicle links (needs root).

Each vehicle's ``uas_host`` runs in a network namespace of its own, the simulator, the
service and the recorder in a ground namespace, all on the TAP interfaces of an
:mod:`l2f_sim.radio_links` switch (:mod:`l2f_sim.net_hosts`, UDP only, multicast
discovery). Every link between two vehicles delays each frame by ``delay`` and loses a
share ``loss`` of them; the ground's links are clean (the simulator stands for each
vehicle's own sensors and motors). A look-ahead of the plan is one frame (1,064 bytes), a
revised one two (float32, tube centres only where they differ from the positions). A
message is lost whenever one of its IP fragments is: a look-ahead of float64 arrays with
every tube centre (3,044 bytes, three fragments) would be lost about ``1 - (1 - loss)^3``
of the time.

For each scenario, delay and loss it flies the scenario closed loop in real time and
reports: the flown minimum pairwise separation (inf-norm, bag odometry) against δ,
collisions, how long the simulator held t = 0 for every node's readiness (the fleet's
discovery over the links, with ``fleet_size``), the protocol's events (columns: ``res``
resolved, ``rt`` proposals sent, i.e. exchanges that waited for the high's outcome,
``tmo`` exchange timeouts, ``exp`` expired look-aheads, ``fb`` fallback policy, ``pm``
vehicles that started without having discovered the whole fleet), the resolution
latency p50 / p99 [ms] and the share of V2V frames the switch lost.

Usage::

    sudo python benchmarks/bench_radio_links.py [--scenarios headon_2uas crossing_2uas]
        [--delays 0 0.1 0.2] [--losses 0 0.25] [--repeats 1] [--peer-wait on|off]
        [--param KEY=VALUE ...] [--out runs/bench/radio_links.json]

``--peer-wait off`` flies without the start-up wait for the fleet's broadcasters
(``fleet_size`` 0), for comparison.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
for _pkg in ("l2f_core", "l2f_sim", "l2f_deconflict", "l2f_planner"):
    sys.path.insert(0, str(ROOT / "ros2_ws" / "src" / _pkg))

EVENTS = (
    "conflict_detected",
    "resolved",
    "proposal_sent",
    "adoption_noted",
    "exchange_timeout",
    "exchange_rejected",
    "late_outcome",
    "peer_expired",
    "fallback_policy",
    "resolution_failed",
    "campc_failed",
    "peers_missing",
    "repeat_answered",
    "late_proposal_followed",
    "unanswered_conflict",
)


def _one(
    scenario: str,
    delay: float,
    loss: float,
    seed: int,
    work: Path,
    peer_wait: bool = True,
    params: dict | None = None,
) -> dict:
    from l2f_sim.analysis import analyze_bag
    from l2f_sim.bag import l2f_typestore
    from l2f_sim.net_hosts import NetworkHosts, fly_on_hosts
    from l2f_sim.scenario import load_scenario

    sc = load_scenario(scenario)
    vehicles = [f"u{i}" for i in sc.uas_ids]
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(150 + seed % 50)
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    tag = f"l2b{os.getpid() % 1000}"
    out = work / f"{scenario}-d{delay}-l{loss}-{seed}"
    t0 = time.monotonic()
    with NetworkHosts(tag, ["gnd", *vehicles], radio=True) as hosts:
        for a in vehicles:
            for b in vehicles:
                if a != b:
                    hosts.set_link(a, b, delay, loss)
        try:
            overrides = {**(params or {}), **({} if peer_wait else {"fleet_size": 0})}
            bag = fly_on_hosts(sc, out, env, hosts, ca_mpc_overrides=overrides)
            error = None
        except RuntimeError as exc:
            bag, error = None, str(exc)[:500]
        hosts.close()
        stats = hosts.radio_stats or {}
    row = {"scenario": scenario, "delay_s": delay, "loss": loss, "seed": seed}
    row["peer_wait"] = peer_wait
    row["params"] = params or {}
    row["wall_s"] = time.monotonic() - t0
    v2v = [v for k, v in stats.items() if "gnd" not in k]
    sent = sum(v["sent"] for v in v2v)
    dropped = sum(v["dropped"] for v in v2v)
    row["v2v_frames"] = sent + dropped
    row["v2v_frames_lost"] = dropped / max(sent + dropped, 1)
    if bag is None:
        row["error"] = error
        return row
    log = (out / "logs" / "simulator.log").read_text(errors="replace")
    wait = re.search(r"clock started after ([0-9.]+) s", log)
    row["start_wait_s"] = float(wait.group(1)) if wait else None  # the held t = 0
    m = analyze_bag(bag, typestore=l2f_typestore())
    row["delta"] = m.delta
    row["min_separation_m"] = m.min_separation_m
    row["delta_kept"] = bool(m.min_separation_m is not None and m.min_separation_m >= m.delta)
    row["collisions"] = len(m.collisions)
    row["events"] = {k: int(m.event_counts.get(k, 0)) for k in EVENTS}
    lat = m.resolution_latency_s
    row["latency_p50_ms"] = 1e3 * lat["p50"] if lat.get("count") else None
    row["latency_p99_ms"] = 1e3 * lat["p99"] if lat.get("count") else None
    row["missed_cycles"] = sum(x["missed"] for x in m.missed_cycles.values())
    row["cycles"] = sum(x["cycles"] for x in m.missed_cycles.values())
    return row


def _table(rows: list[dict]) -> str:
    head = (
        f"{'scenario':16s} {'delay':>6s} {'loss':>5s} {'lost':>5s} {'sep m':>7s} {'δ':>3s} "
        f"{'res':>4s} {'rt':>3s} {'tmo':>4s} {'exp':>4s} {'fb':>3s} {'pm':>3s} {'p50':>6s} "
        f"{'p99':>6s}"
    )
    lines = [head]
    for r in rows:
        if "error" in r:
            lines.append(f"{r['scenario']:16s} {r['delay_s']:6.2f} {r['loss']:5.2f} ERROR")
            continue
        e = r["events"]

        def ms(v):
            return f"{v:6.0f}" if v is not None else "     -"

        lines.append(
            f"{r['scenario']:16s} {r['delay_s']:6.2f} {r['loss']:5.2f} "
            f"{r['v2v_frames_lost']:5.2f} {r['min_separation_m']:7.3f} "
            f"{'yes' if r['delta_kept'] else 'NO':>3s} {e['resolved']:4d} "
            f"{e['proposal_sent']:3d} "
            f"{e['exchange_timeout']:4d} {e['peer_expired']:4d} {e['fallback_policy']:3d} "
            f"{e['peers_missing']:3d} "
            f"{ms(r['latency_p50_ms'])} {ms(r['latency_p99_ms'])}"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=["headon_2uas", "crossing_2uas"])
    ap.add_argument("--delays", nargs="+", type=float, default=[0.0, 0.1, 0.2])
    ap.add_argument("--losses", nargs="+", type=float, default=[0.0, 0.25])
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument(
        "--peer-wait",
        choices=["on", "off"],
        default="on",
        help="off: the CA-MPC nodes do not wait to discover the fleet (fleet_size 0)",
    )
    ap.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a CA-MPC node parameter over the scenario's (YAML value), e.g. "
        "adopt_when_clear=false: every exchange then waits for the high's outcome",
    )
    ap.add_argument("--out", default="runs/bench/radio_links.json")
    args = ap.parse_args(argv)
    params = {}
    for item in args.param:
        key, sep, value = item.partition("=")
        if not sep or not key:
            ap.error(f"--param must be KEY=VALUE, got {item!r}")
        params[key] = yaml.safe_load(value)
    if os.geteuid() != 0 or not os.path.exists("/dev/net/tun"):
        print("bench_radio_links: needs root and /dev/net/tun", file=sys.stderr)
        return 2
    rows = []
    with tempfile.TemporaryDirectory(prefix="l2f_radio_") as tmp:
        for scenario in args.scenarios:
            for delay in args.delays:
                for loss in args.losses:
                    for seed in range(args.repeats):
                        wait = args.peer_wait == "on"
                        rows.append(_one(scenario, delay, loss, seed, Path(tmp), wait, params))
                        print(_table(rows[-1:]).splitlines()[-1], flush=True)
    print(_table(rows))
    result = {
        "benchmark": "radio_links",
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
        "argv": sys.argv[1:],
        "runs": rows,
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
