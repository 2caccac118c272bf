"""The multi-UAS method's guarantee: committed look-aheads stay clear of one another.

Not a rate over seeds: it holds by construction on a perfect link (docs/multi.md, why a
committed look-ahead stays clear), so one converging fleet checked after every UAS'
cycle tests it, whatever that fleet's chaos.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from l2f_core.geometry import first_continuous_conflicts
from l2f_deconflict.multi import MultiConfig, make_multi_agents
from l2f_deconflict.protocol.fleet_sim import converging_fleet

pytestmark = pytest.mark.slow

DT = 0.1
RHO = 0.19
MULTI = MultiConfig(uas_id=1, priority=1, delta=0.1)


def _committed_gaps(agents: dict, k: int) -> float:
    """Smallest distance [m] between any two of ``agents``' committed trajectories from step k.

    From k to the end of the longest window plus one step of hover, between samples too.
    """
    ids = sorted(agents)
    if len(ids) < 2:
        return np.inf
    n1 = MULTI.horizon + MULTI.lead_steps + 2
    windows = np.stack([agents[u].intended.at_steps(np.arange(k, k + n1)) for u in ids])
    gap = np.inf
    for i in range(len(ids) - 1):
        _, gaps = first_continuous_conflicts(windows[i], windows[i + 1 :], DT, 1e9)
        gap = min(gap, float(gaps.min()))
    return gap


@pytest.mark.parametrize("budget", [0, 2])
def test_committed_lookaheads_of_a_converging_16_uas_fleet_stay_clear_every_cycle(budget):
    # After every UAS' cycle every pair of committed trajectories keeps delta +
    # separation_margin, and no UAS ever finds nothing clear to fly; also where the
    # searches are cut into cycles of 2 LP solves (cycle_lp_budget).
    seed = 1
    plans = {u: replace(s, rho=RHO) for u, s in converging_fleet(16, seed).items()}
    agents = make_multi_agents(plans, replace(MULTI, cycle_lp_budget=budget))
    committed = {}  # the UAS that have committed a look-ahead (the others fly plans)
    for m in range(20, 110):
        now = DT * m
        for uid in sorted(agents):
            agents[uid].tick(now)
            committed[uid] = agents[uid]
            la = agents[uid].lookahead(now)
            for other in agents.values():
                other.on_lookahead(la, now)
            gap = _committed_gaps(committed, m)
            assert gap >= MULTI.resolve_delta - 1e-9, (seed, now, uid, gap)
    assert sum(a.stats["uncleared"] + a.stats["fallbacks"] for a in agents.values()) == 0
    for agent in agents.values():  # and what they flew stays within the model's bounds
        flown = agent.intended.at_steps(np.arange(20, 110 + MULTI.horizon))
        accel = np.abs(np.diff(flown[:, 3:6], axis=0)) / DT
        assert accel.max() <= MULTI.u_max + 1e-6, (agent.uas_id, accel.max())
    assert sum(a.stats["adopted"] for a in agents.values()) > 0  # the fleet did meet
    continued = sum(a.stats["searches_continued"] for a in agents.values())
    assert (continued > 0) == (budget > 0)
