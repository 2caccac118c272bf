"""Scores of a flown run on cases whose answer is known in closed form."""

import numpy as np

from l2f_deconflict.protocol.fleet_sim import PlanSpec
from l2f_sim.lockstep.harness import FlownRun
from l2f_sim.lockstep.metrics import (
    CONTACT_M,
    deadlocked,
    pair_minima,
    run_metrics,
    time_below,
    tubes_kept,
)
from l2f_sim.lockstep.plans import plan_state


def _run(t, positions, cpu=None) -> FlownRun:
    u = positions.shape[0]
    return FlownRun(
        t,
        np.arange(1, u + 1, dtype=np.int64),
        positions,
        np.zeros_like(positions),
        np.zeros((u, 1)) if cpu is None else cpu,
        np.zeros(u, dtype=np.int64),
        np.zeros(u, dtype=np.int64),
        0,
    )


def _head_on(offset_y: float):
    """A flies +x, B -x, 1 m/s each, ``offset_y`` apart; they pass between two samples."""
    t = np.arange(0.0, 2.0 + 1e-9, 0.02)
    c = 2.01  # x_A - x_B = 2 t - c is +-0.01 at the samples around t = 1.005 s
    a = np.stack([t - c / 2, np.zeros_like(t), np.ones_like(t)], axis=1)
    b = np.stack([-(t - c / 2), np.full_like(t, offset_y), np.ones_like(t)], axis=1)
    return t, np.stack([a, b])


def test_the_closest_approach_between_samples_is_found():
    t, pos = _head_on(0.004)
    minima, at_samples = pair_minima(pos)
    assert abs(at_samples[0, 1] - 0.01) < 1e-9  # what the samples show
    assert abs(minima[0, 1] - 0.004) < 1e-9  # only between samples


def test_time_below_delta_of_two_straight_lines():
    t, pos = _head_on(0.03)
    # |x_A - x_B| = |2 t - c| < 0.1 for 0.1 s; the y offset is below delta throughout.
    assert abs(time_below(pos, t, 0.1) - 0.1) < 1e-9
    assert time_below(pos, t, 0.02) == 0.0


def test_a_run_counts_the_pair_closer_than_contact_as_a_collision():
    t, pos = _head_on(CONTACT_M / 2)
    plans = {
        u: PlanSpec(0.0, 0.02, np.hstack([pos[u - 1], np.zeros_like(pos[u - 1])]), 0.2, u)
        for u in (1, 2)
    }
    r = run_metrics(_run(t, pos), plans, 0.1)
    assert r["collisions"] == 1 and abs(r["min_separation_m"] - CONTACT_M / 2) < 1e-6
    assert r["reached"] == 2 and r["missions_kept"] == 2 and not r["deadlock"]


def test_a_vehicle_stopped_short_of_its_goal_is_deadlocked():
    t = np.arange(0.0, 12.0, 0.02)
    states = np.zeros((51, 6))
    states[:, 0] = np.linspace(0.0, 5.0, 51)  # 5 m in 5 s from t0 = 1 s
    states[:, 3] = 1.0
    plan = PlanSpec(1.0, 0.1, states, 0.3, 1)
    flying = plan_state(plan, t)[0]
    stopped = flying.copy()
    stopped[:, 0] = np.minimum(stopped[:, 0], 1.0)  # stops after 1 m, at t = 2 s
    run = _run(t, np.stack([flying, stopped + np.array([0, 1.0, 0])]))
    plans = {1: plan, 2: PlanSpec(1.0, 0.1, states + [0, 1.0, 0, 0, 0, 0], 0.3, 2)}
    assert deadlocked(run, plans).tolist() == [False, True]
    assert tubes_kept(run, plans).tolist() == [True, False]
    r = run_metrics(run, plans, 0.1)
    assert r["deadlock"] and r["reached"] == 1 and r["completion_s"] is None


def test_a_vehicle_waiting_less_than_five_seconds_is_not_deadlocked():
    t = np.arange(0.0, 12.0, 0.02)
    x = np.where(t < 2.0, 0.0, np.where(t < 6.0, 1.0, np.minimum(1.0 + (t - 6.0), 5.0)))
    pos = np.stack([x, np.zeros_like(t), np.ones_like(t)], axis=1)[None]
    states = np.zeros((51, 6))
    states[:, 0] = np.linspace(0.0, 5.0, 51)
    plans = {1: PlanSpec(1.0, 0.1, states, 10.0, 1)}
    assert deadlocked(_run(t, pos), plans).tolist() == [False]
