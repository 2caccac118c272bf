"""The lockstep loop: vehicles, the link's delay and seeded loss, plans flown as they are,
the multi method's settings."""

from dataclasses import replace

import numpy as np
import pytest

from l2f_deconflict.nodes.ca_mpc_parameters import multi_config
from l2f_sim.lockstep.generators import parse_generator
from l2f_sim.lockstep.harness import HarnessConfig, draws, fly
from l2f_sim.lockstep.methods import Command, FleetMethod, Message, NoneMethod
from l2f_sim.lockstep.metrics import run_metrics
from l2f_sim.lockstep.protocol_methods import ProtocolMethod, node_parameters
from l2f_sim.lockstep.registry import make_method

pytestmark = pytest.mark.fleet


class Echo(FleetMethod):
    """Hovers; UAS 1 sends one message at its first cycle; arrivals are recorded."""

    def __init__(self, reactive: bool) -> None:
        self.reactive = reactive
        self.arrivals: list[tuple[int, float]] = []

    def start(self, plans, delta, seed):
        self.hover = {u: s.states[0, 0:3] for u, s in plans.items()}

    def cycle(self, uid, now, inbox, state):
        self.arrivals += [(uid, now) for _ in inbox]
        if uid == 1 and now == 0.0:
            return [Message("ping", 1, None, 10)]
        return []

    def on_message(self, uid, now, message):
        self.arrivals.append((uid, now))
        return []

    def setpoint(self, uid, t):
        return Command(self.hover[uid], np.zeros(3), np.zeros(3))


def _plans(n=3):
    return parse_generator(f"circle_swap:n={n}").plans(0)


@pytest.mark.parametrize(("reactive", "expected"), [(True, 0.05), (False, 0.1)])
def test_a_message_arrives_after_the_delay(reactive, expected):
    method = Echo(reactive)
    run = fly(_plans(), method, 0.1, 0, HarnessConfig(delay_s=0.05, tail_s=0.0))
    assert sorted(u for u, _ in method.arrivals) == [2, 3]
    assert all(abs(t - expected) < 1e-9 for _, t in method.arrivals)
    assert run.messages.tolist() == [1, 0, 0] and run.bytes_sent.tolist() == [10, 0, 0]


def test_loss_draws_are_reproducible_per_seed():
    assert np.array_equal(draws(4, 200, 0.3), draws(4, 200, 0.3))
    assert not np.array_equal(draws(4, 200, 0.3), draws(5, 200, 0.3))
    config = HarnessConfig(loss=0.3, delay_s=0.1)
    a = fly(_plans(6), make_method("orca"), 0.1, 4, config)
    b = fly(_plans(6), make_method("orca"), 0.1, 4, config)
    c = fly(_plans(6), make_method("orca"), 0.1, 5, config)
    assert a.lost == b.lost > 0 and np.array_equal(a.positions, b.positions)
    assert c.lost != a.lost or not np.array_equal(a.positions, c.positions)


def test_vehicles_fly_within_the_limits_at_50_hz():
    run = fly(_plans(4), NoneMethod(), 0.1, 0)
    assert np.max(np.diff(run.t)) <= 0.02 + 1e-12
    assert run.positions.shape == (4, len(run.t), 3)
    assert np.abs(run.velocities).max() <= 2.0 + 1e-12
    acc = np.diff(run.velocities, axis=1) / 0.02
    assert np.abs(acc).max() <= 5.9 + 1e-9


def test_plans_flown_as_they_are_lose_delta_in_a_circle_swap():
    plans = parse_generator("circle_swap:n=8").plans(0)
    r = run_metrics(fly(plans, NoneMethod(), 0.1, 0), plans, 0.1)
    assert r["min_separation_m"] < 0.1 and r["collisions"] > 0 and r["time_below_delta_s"] > 0
    assert r["reached"] == 8 and r["missions_kept"] == 8 and not r["deadlock"]
    assert r["messages_per_uas_s"] == 0.0


def test_orca_keeps_delta_in_jittered_circle_swaps():
    for seed in range(3):
        plans = parse_generator("circle_swap:n=8").plans(seed)
        r = run_metrics(fly(plans, make_method("orca"), 0.1, seed), plans, 0.1)
        assert r["min_separation_m"] >= 0.1, (seed, r)
        assert r["reached"] == 8 and not r["deadlock"]


def test_physics_flies_the_crazyflies_close_to_the_double_integrator_until_they_meet():
    plans = parse_generator("circle_swap:n=4").plans(0)
    model = fly(plans, NoneMethod(), 0.1, 0)
    physics = fly(plans, NoneMethod(), 0.1, 0, HarnessConfig.with_physics())
    assert np.allclose(np.diff(physics.t), 1 / 60)
    # Before the vehicles meet (the plans cross at the centre halfway) both track the plans.
    early = 3.0
    m = model.positions[:, np.searchsorted(model.t, early)]
    p = physics.positions[:, np.searchsorted(physics.t, early)]
    assert 1e-4 < np.abs(m - p).max() < 0.03
    # Flown as they are, the plans make the Crazyflies touch: PyBullet's contacts throw
    # them off the plans, where the double integrator flies through its neighbours.
    end_model = np.abs(model.positions[:, -1] - [plans[u].states[-1, 0:3] for u in sorted(plans)])
    end_phys = np.abs(physics.positions[:, -1] - [plans[u].states[-1, 0:3] for u in sorted(plans)])
    assert end_model.max() < 0.01 and end_phys.max() < 0.05
    worst = max(
        float(
            np.abs(physics.positions[:, k] - model.positions[:, np.searchsorted(model.t, t)]).max()
        )
        for k, t in enumerate(physics.t)
        if t <= model.t[-1]
    )
    assert worst > 0.05


def test_physics_needs_a_sample_rate_that_divides_the_physics_rate():
    with pytest.raises(ValueError, match="sample_hz 50.0 must divide the physics rate 240"):
        HarnessConfig(physics=True)


def test_the_multi_method_flies_the_settings_the_ca_mpc_node_flies():
    # The node converts config/onboard.yaml over its parameter table with multi_config;
    # the lockstep agents take the same conversion, with each plan's id and priority and
    # the fleet's size (the node's fleet_size, which ./l2f sim sets).
    plans = parse_generator("circle_swap:n=3").plans(0)
    method = ProtocolMethod("multi", {"hold_backoff": 2})
    method.start(plans, 0.1, 0)
    node = multi_config(node_parameters("multi"))
    for uid, agent in method.agents.items():
        expected = replace(
            node, uas_id=uid, priority=plans[uid].priority, hold_backoff=2, fleet_size=3
        )
        assert agent.config == expected
