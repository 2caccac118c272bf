"""What a cycle's conflict check costs each UAS: all peers in one batch against one at a time.

At every new step each lower-priority UAS checks every live peer it yields to (Definition
1, and between samples with ``segment_separation``) for a conflict in its window. This
benchmark builds :func:`l2f_deconflict.protocol.fleet_sim.converging_fleet` (n UAS crossing one
point), gives every agent every peer's look-ahead at a time when they are converging, and
times, per agent and step:

* ``batched``: :meth:`ProtocolAgent.conflict_request` as shipped (the peers not cached
  this step checked in one pass);
* ``one_at_a_time``: the same checks, one :meth:`ProtocolAgent._check_peers` call per
  peer (the unbatched check, for comparison);
* ``peer_window`` / ``peer_states``: building one peer's window states.

Both ways must name the same conflicts (asserted). Medians of ``--repeats`` timings
within this one run; machines here are shared, so compare the ratio.

Usage::

    python benchmarks/bench_conflict_checks.py [--sizes 8,16,32] [--repeats 30]
        [--out runs/bench/bench_conflict_checks.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "ros2_ws" / "src" / "l2f_deconflict"))

from l2f_deconflict.protocol import (  # noqa: E402
    ProtocolConfig,
    grid_index,
    peer_states,
    peer_window,
)
from l2f_deconflict.protocol.fleet_sim import converging_fleet, make_agents  # noqa: E402

T_CHECK = 3.5
"""Time of the checks [s]: the fleet is converging on its centre (legs start at ~2 s)."""


def _fleet(n: int):
    base = ProtocolConfig(
        uas_id=1, priority=1, delta=0.1, separation_margin=0.04, segment_separation=True
    )
    agents = make_agents(converging_fleet(n, seed=0), base)
    las = {u: a.lookahead(T_CHECK) for u, a in agents.items()}
    for u, a in agents.items():
        for v, la in las.items():
            if v != u:
                a.on_lookahead(la, T_CHECK)
    return agents


def _one_at_a_time(agent, now: float):
    """The earliest conflict, checking each peer alone (what the cache held per peer)."""
    cfg = agent.config
    k_a = grid_index(now, cfg.dt) + cfg.lead_steps
    ks = np.arange(k_a, k_a + cfg.horizon + 1)
    mine = agent.intended.at_steps(ks)
    best = None
    for uid in sorted(agent._peers):
        la = agent._peers[uid].la
        if (la.priority, uid) <= (cfg.priority, agent.uas_id):
            continue
        (hit,) = agent._check_peers(mine, [la], ks)
        if hit is not None and (best is None or hit[0] < best[0]):
            best = (hit[0], uid)
    return best


def _batched(agent, now: float):
    agent._checks.clear()  # a new step: nothing cached
    req = agent.conflict_request(now)
    return None if req is None else (req.first_conflict, req.peer)


def _median_us(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times) * 1e6)


def bench(n: int, repeats: int) -> dict:
    agents = _fleet(n)
    rows = {"n": n, "agents": n}
    checked = conflicts = 0
    batched, single = [], []
    for agent in agents.values():
        a, b = _batched(agent, T_CHECK), _one_at_a_time(agent, T_CHECK)
        if a != b:
            raise RuntimeError(f"uas {agent.uas_id}: batched {a} != one at a time {b}")
        conflicts += a is not None
        checked += sum(
            (la.priority, u) > (agent.config.priority, agent.uas_id)
            for u, la in ((u, v.la) for u, v in agent._peers.items())
        )
        batched.append(_median_us(lambda ag=agent: _batched(ag, T_CHECK), repeats))
        single.append(_median_us(lambda ag=agent: _one_at_a_time(ag, T_CHECK), repeats))
    la = next(iter(agents[1]._peers.values())).la
    k = grid_index(T_CHECK, 0.1) + 2
    ks = np.arange(k, k + 41)
    rows.update(
        peers_checked_per_agent=checked / n,
        agents_in_conflict=conflicts,
        batched_us_per_agent=float(np.median(batched)),
        one_at_a_time_us_per_agent=float(np.median(single)),
        speedup=float(np.median(single) / np.median(batched)),
        peer_window_us=_median_us(lambda: peer_window(la, k, 41, 0.1), 200),
        peer_states_us=_median_us(lambda: peer_states(la, ks, 0.1), 200),
    )
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="8,16,32")
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--out", default="runs/bench/bench_conflict_checks.json")
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    if not sizes or min(sizes) < 2:
        ap.error(f"--sizes must be fleet sizes >= 2, got {args.sizes!r}")
    if args.repeats < 1:
        ap.error(f"--repeats must be >= 1, got {args.repeats}")
    rows = [bench(n, args.repeats) for n in sizes]
    print(
        f"{'n':>4} {'peers':>6} {'in conflict':>11} {'batched':>10} {'one by one':>11} "
        f"{'ratio':>6} {'window':>8} {'states':>8}"
    )
    for r in rows:
        print(
            f"{r['n']:>4} {r['peers_checked_per_agent']:>6.1f} {r['agents_in_conflict']:>11} "
            f"{r['batched_us_per_agent']:>8.0f}us {r['one_at_a_time_us_per_agent']:>9.0f}us "
            f"{r['speedup']:>6.1f} {r['peer_window_us']:>6.1f}us {r['peer_states_us']:>6.1f}us"
        )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    res = {"machine": platform.platform(), "t_check_s": T_CHECK, "rows": rows}
    out.write_text(json.dumps(res, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
