"""A dense fleet flown in process: 24 UAS swap places around the pillar (``circle_swap``).

The plans come from the planner (``l2f sim``'s planning step), the protocol agents fly the
scenario's CA-MPC settings as the nodes do, with random cycle phases and message latency.
Whether a 24-UAS swap keeps delta is a rate over seeds, not a property of one seed (which
seed separates flips with the arithmetic path: ``./l2f bench arithmetic_paths``); the
rate is measured by ``benchmarks/bench_protocol.py --scenario circle_swap --set n=24
--scenario-only --seeds 6`` (docs/protocol.md). What holds on every seed is asserted here:
every revision flown stays inside its shrunk tube, and no UAS runs two exchanges at once.
"""

from __future__ import annotations

import numpy as np
import pytest

from l2f_deconflict.campc import CampcConfig
from l2f_deconflict.protocol import EventCode, ProtocolConfig
from l2f_deconflict.protocol.fleet_sim import FleetSimConfig, PlanSpec, run_fleet
from l2f_sim.scenario import load_scenario
from l2f_sim.sim_cli import plan_scenario

pytestmark = pytest.mark.fleet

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


def _fly(sc, plans):
    settings = sc.deconfliction.ca_mpc_parameters()
    assert settings.pop("smooth_inputs") and settings.pop("input_rate_weight") == 0.0
    base = ProtocolConfig(uas_id=1, priority=1, delta=sc.delta, **settings)
    ids = sorted(plans)
    rng = np.random.default_rng(SEED)
    sim = FleetSimConfig(
        duration_s=sc.timing.start_delay_s + next(iter(plans.values())).states.shape[0] * 0.1 + 1,
        phases={u: float(rng.uniform(0.0, 0.1)) for u in ids},
        latency_s=float(0.01 + 0.01 * rng.uniform()),
        policy=sc.deconfliction.policy,
    )
    return run_fleet(plans, base, sim, CampcConfig.smooth())


def test_a_dense_crossing_flies_every_revision_inside_its_tube(circle_swap):
    sc, plans = circle_swap
    assert sc.deconfliction.avoid_others == 16  # what the scenario ships
    run = _fly(sc, plans)
    assert run.adoptions(), "no revision was flown: the test is vacuous"
    for u in plans:
        assert run.tube_excess(u) <= -sc.deconfliction.tube_margin + 1e-6, u
    pending: dict[int, int] = {}
    ends = (
        EventCode.RESOLVED,
        EventCode.RESOLUTION_FAILED,
        EventCode.EXCHANGE_REJECTED,
        EventCode.EXCHANGE_TIMEOUT,
    )
    for _, u, e in run.events:
        if e.code is EventCode.PROPOSAL_SENT:
            assert u not in pending, f"UAS {u} started a second exchange"
            pending[u] = e.peer
        elif u in pending and e.peer == pending[u] and e.code in ends:
            del pending[u]
