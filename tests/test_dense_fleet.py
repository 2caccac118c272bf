"""A dense fleet flown in process: 24 UAS swap places around the pillar (``circle_swap``).

The plans come from the planner (``l2f sim``'s planning step), the protocol agents fly the
scenario's CA-MPC settings as the nodes do, with random cycle phases and message latency
(``benchmarks/bench_protocol.py --scenario circle_swap --set n=24 --scenario-only
--avoid-others 3|16`` flies ``--seeds`` such runs and reports the share separated). Seed 2
is one that the narrow setting loses. Both arms fly the nearest further UAS in every solve
and every revision through the high's outcome (``others_rule: nearest``,
``adopt_when_clear: false``): with the shipped settings (``violated``, ``true``) seed 2
keeps delta with 3 as well (0.141 m).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from l2f_deconflict.campc import CampcConfig
from l2f_deconflict.protocol import ProtocolConfig
from l2f_deconflict.protocol.fleet_sim import FleetSimConfig, PlanSpec, run_fleet
from l2f_sim.scenario import load_scenario
from l2f_sim.sim_cli import plan_scenario

N_UAS = 24
SEED = 2


@pytest.fixture(scope="module")
def circle_swap(tmp_path_factory):
    sc = load_scenario("circle_swap", {"n": N_UAS})
    work = tmp_path_factory.mktemp("circle_swap")
    plan_scenario(sc, work)
    with np.load(work / "plan.npz") as z:
        plans = {
            int(u): PlanSpec(
                sc.timing.start_delay_s,
                float(z["dt"]),
                np.hstack([z["positions"][i], z["velocities"][i]]),
                float(z["rho"][i]),
                int(u),
            )
            for i, u in enumerate(z["uas_ids"])
        }
    return sc, plans


def _fly(sc, plans, avoid_others: int):
    settings = sc.deconfliction.ca_mpc_parameters()
    assert settings.pop("smooth_inputs") and settings.pop("input_rate_weight") == 0.0
    settings["avoid_others"] = avoid_others
    settings["others_rule"] = "nearest"
    settings["adopt_when_clear"] = False
    base = ProtocolConfig(uas_id=1, priority=1, delta=sc.delta, **settings)
    ids = sorted(plans)
    rng = np.random.default_rng(SEED)
    sim = FleetSimConfig(
        duration_s=sc.timing.start_delay_s + next(iter(plans.values())).states.shape[0] * 0.1 + 1,
        phases={u: float(rng.uniform(0.0, 0.1)) for u in ids},
        latency_s=float(0.01 + 0.01 * rng.uniform()),
        policy=sc.deconfliction.policy,
    )
    run = run_fleet(plans, base, sim, CampcConfig.smooth())
    sep = min(run.pair_min_separation(a, b, True) for a, b in itertools.combinations(ids, 2))
    return run, sep


def test_avoiding_more_further_peers_separates_a_dense_crossing(circle_swap):
    # Resolved pair by pair against only the 3 nearest further UAS, a UAS between several
    # higher-priority ones revises against one after the other, each revision into the
    # next conflict, and its own lows' proposals go stale: delta is lost. Keeping apart
    # from up to 16 further UAS in each CA-MPC separates the same run.
    sc, plans = circle_swap
    assert sc.deconfliction.avoid_others == 16  # what the scenario ships
    _, narrow = _fly(sc, plans, 3)
    wide_run, wide = _fly(sc, plans, 16)
    assert wide >= sc.delta > narrow
    for u in plans:  # every revision flown stays in its tube
        assert wide_run.tube_excess(u) <= -sc.deconfliction.tube_margin + 1e-6
