"""Scenario generators of the lockstep harness: limits, seeds, and their command-line specs."""

import numpy as np
import pytest

from l2f_sim.lockstep.generators import GENERATORS, parse_generator
from l2f_sim.lockstep.plans import plan_point, plan_state, plans_duration


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_every_generator_flies_within_the_papers_limits_from_separate_starts(name):
    plans = parse_generator(f"{name}:n=12").plans(3)
    assert sorted(plans) == list(range(1, 13))
    t = np.arange(0.0, plans_duration(plans) + 0.5, 0.01)
    states = [plan_state(s, t) for s in plans.values()]
    for _, v, a in states:
        assert np.abs(v).max() <= 2.0 and np.abs(a).max() <= 5.9
    starts = np.array([p[0] for p, _, _ in states])
    goals = np.array([p[-1] for p, _, _ in states])
    for ends in (starts, goals):
        gaps = np.abs(ends[:, None] - ends[None]).max(axis=-1) + 10 * np.eye(12)
        assert gaps.min() >= 0.29
    assert all(s.rho == 0.25 for s in plans.values())


def test_a_seed_gives_the_same_plans_and_another_seed_others():
    spec = parse_generator("circle_swap:n=8,radius=3,jitter=0.05")
    a, b, c = spec.plans(1), spec.plans(1), spec.plans(2)
    assert all(np.array_equal(a[u].states, b[u].states) and a[u].t0 == b[u].t0 for u in a)
    assert any(not np.array_equal(a[u].states, c[u].states) for u in a)


def test_the_symmetric_circle_is_exactly_symmetric():
    plans = parse_generator("symmetric_circle:n=8").plans(5)
    assert len({s.t0 for s in plans.values()}) == 1
    starts = np.array([s.states[0, 0:3] for s in plans.values()])
    goals = np.array([s.states[-1, 0:3] for s in plans.values()])
    np.testing.assert_allclose(goals[:, 0:2], -starts[:, 0:2], atol=1e-12)


def test_crossings_are_at_the_stated_density():
    per_m3 = parse_generator("crossings:n=16,density=0.5").plans(0)
    pos = np.array([s.states[0, 0:3] for s in per_m3.values()])
    side = (16 / 0.5) ** (1 / 3)
    assert np.all(np.ptp(pos, axis=0) <= side)
    per_m2 = parse_generator("crossings:n=16,density=0.25,per=m2,height=1").plans(0)
    pos = np.array([s.states[0, 0:3] for s in per_m2.values()])
    assert np.all(np.ptp(pos[:, 0:2], axis=0) <= 8.0) and np.ptp(pos[:, 2]) <= 1.0


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("circle_swop:n=8", "circle_swop"),
        ("circle_swap:n=1", "circle_swap.n"),
        ("circle_swap:n=8.5", "circle_swap.n"),
        ("circle_swap:radius=abc", "circle_swap.radius"),
        ("circle_swap:radius=0.2", "radius"),
        ("circle_swap:jitter=nan", "circle_swap.jitter"),
        ("circle_swap:speed=2", "circle_swap.speed"),
        ("circle_swap:n", "circle_swap"),
        ("crossings:per=m4", "crossings.per"),
        ("crossings:n=64,density=20", "density"),
    ],
)
def test_a_bad_spec_is_refused_naming_its_parameter(text, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        parse_generator(text).plans(0)


def test_a_spec_names_every_parameter_it_flies():
    spec = parse_generator("corridors:n=8,gap=0.5")
    assert spec.text == "corridors:n=8,length=6.0,width=0.3,gap=0.5,rho=0.25"
    assert parse_generator(spec.text) == spec


def test_a_plan_at_one_time_is_the_plan_at_many():
    spec = parse_generator("sphere_swap:n=4").plans(1)[2]
    t = np.r_[0.0, spec.t0, np.linspace(0.0, 12.0, 301), 11.0]
    p, v, a = plan_state(spec, t)
    for j, tj in enumerate(t):
        one = plan_point(spec, tj)
        for k in range(3):
            np.testing.assert_allclose(one[k], (p, v, a)[k][j], atol=1e-9)
