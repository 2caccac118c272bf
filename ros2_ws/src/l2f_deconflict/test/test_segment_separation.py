"""Separation between the samples: the paper's sampled constraints let UAS pass through
each other within one step; segment constraints and bridged decisions do not."""

from __future__ import annotations

import numpy as np
import pytest

from l2f_core.geometry import (
    bridge_opposite_faces,
    chord_minima,
    continuous_separation,
    first_continuous_conflict,
    first_continuous_conflicts,
    opposite_face,
    segment_excursion,
    segment_separation_lower_bound,
    separation_inf,
)
from l2f_core.min_jerk import rest_to_rest
from l2f_core.model import DoubleIntegrator
from l2f_deconflict.campc import OTHERS_WEIGHT, CampcConfig, CampcSolver
from l2f_deconflict.case import ConflictCase
from l2f_deconflict.l2f import final_check
from l2f_deconflict.policies import greedy_decisions
from l2f_deconflict.scenarios import generate

DELTA = 0.1
MODEL = DoubleIntegrator()


def _headon(rho: float = 0.19) -> ConflictCase:
    """Two UAS meeting nose to nose on the x axis at 1.9 m/s each (the shipped headon)."""
    p1, v1 = rest_to_rest([-1.5, 0.0, 1.0], [1.5, 0.0, 1.0], 4.0, 0.1)
    p2, v2 = rest_to_rest([1.5, 0.0, 1.0], [-1.5, 0.0, 1.0], 4.0, 0.1)
    return ConflictCase(np.hstack([p1, v1]), np.hstack([p2, v2]), rho, rho, DELTA, 0.1)


def _algorithm1(case: ConflictCase, d: np.ndarray, segment: bool):
    # Smooth inputs (the paper's slack optimum, inputs closest to the plan's): the
    # faithful LP's vertex inputs wander over the whole tube, which can hide the effect.
    cfg = CampcConfig.smooth(segment_separation=segment)
    s1 = CampcSolver(MODEL, case.n_steps, -1, config=cfg)
    s2 = CampcSolver(MODEL, case.n_steps, +1, config=cfg)
    r1 = s1.solve(case.x1, case.x2, case.rho1, d, case.delta)
    if r1.zero_slack:
        return r1, None, r1.states, case.x2
    r2 = s2.solve(case.x2, r1.states, case.rho2, d, case.delta)
    return r1, r2, r1.states, r2.states


def test_continuous_separation_is_exact_zoh_and_contains_the_samples():
    rng = np.random.default_rng(3)
    u1, u2 = rng.uniform(-5.9, 5.9, (2, 40, 3))
    x1 = MODEL.simulate(np.r_[0.0, 0, 1, 1.0, 0, 0], u1)
    x2 = MODEL.simulate(np.r_[0.3, 0, 1, -1.0, 0, 0], u2)
    fine = continuous_separation(x1, x2, 0.1, substeps=10)
    np.testing.assert_allclose(fine[::10], separation_inf(x1[:, :3], x2[:, :3]), atol=1e-12)
    # A finer ZOH roll-out of the same inputs agrees point for point.
    m_fine = DoubleIntegrator(dt=0.01, u_max=1e3, v_max=1e3)
    y1 = m_fine.simulate(x1[0], np.repeat(u1, 10, axis=0))
    y2 = m_fine.simulate(x2[0], np.repeat(u2, 10, axis=0))
    np.testing.assert_allclose(fine, separation_inf(y1[:, :3], y2[:, :3]), atol=1e-9)


def test_chord_minima_agree_with_a_dense_evaluation_of_the_chord():
    rng = np.random.default_rng(7)
    z0 = rng.uniform(-0.3, 0.3, (400, 3))
    z1 = rng.uniform(-0.3, 0.3, (400, 3))
    z1[:50] = z0[:50]  # a pair at rest: every s is a minimum
    z1[50:100, 1:] = z0[50:100, 1:]  # one axis moving only
    z1[100:150] = -z0[100:150]  # through the origin: minimum 0 at s = 1/2
    minima, s = chord_minima(z0, z1)
    dense = np.linspace(0.0, 1.0, 20001)
    path = z0[:, None, :] + dense[None, :, None] * (z1 - z0)[:, None, :]
    reference = np.abs(path).max(axis=-1).min(axis=1)
    assert np.all(minima <= reference + 1e-12)
    assert np.all(reference - minima <= 0.6 * 1e-4)  # the grid's spacing times the speed
    assert np.all((s >= 0.0) & (s <= 1.0))
    at_s = np.abs(z0 + s[:, None] * (z1 - z0)).max(axis=1)
    assert np.allclose(at_s, minima, atol=1e-12)
    assert np.allclose(minima[100:150], 0.0, atol=1e-12)
    assert np.all(minima <= np.minimum(np.abs(z0).max(1), np.abs(z1).max(1)) + 1e-15)


def test_chord_minima_reject_mismatched_or_non_finite_input():
    with pytest.raises(ValueError, match="one shape"):
        chord_minima(np.zeros((3, 3)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="finite"):
        chord_minima(np.full((1, 3), np.nan), np.zeros((1, 3)))


def test_segment_lower_bound_never_exceeds_the_true_minimum_of_a_step():
    rng = np.random.default_rng(5)
    tight = 0
    for trial in range(50):
        u1, u2 = rng.uniform(-5.9, 5.9, (2, 40, 3))
        x1 = MODEL.simulate(np.r_[rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3)], u1)
        x2 = MODEL.simulate(np.r_[rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3)], u2)
        bound = segment_separation_lower_bound(x1, x2, 0.1)
        fine = continuous_separation(x1, x2, 0.1, substeps=50)
        per_step = np.minimum(fine[:-1].reshape(40, 50).min(axis=1), fine[50::50])
        assert np.all(bound <= per_step + 1e-12), f"trial {trial}"
        tight += int(np.sum(per_step - bound < 0.05))
    assert tight > 0  # the bound is not vacuous: it comes within 5 cm on some steps
    with pytest.raises(ValueError, match=r"shape \(N\+1, 6\)"):
        segment_separation_lower_bound(np.zeros((1, 6)), np.zeros((1, 6)), 0.1)


def test_first_continuous_conflict_matches_the_full_fine_check():
    # The receivers' conflict check evaluates finely only the steps the lower bound cannot
    # clear: first conflict step and minimum gap must be those of the full check.
    rng = np.random.default_rng(11)
    found = {"none": 0, "step": 0, "end": 0}
    for trial in range(400):
        u1, u2 = rng.uniform(-5.9, 5.9, (2, 40, 3))
        x1 = MODEL.simulate(np.r_[rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3)], u1)
        x2 = MODEL.simulate(np.r_[rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3)], u2)
        if trial % 4 == 0:  # also pairs that only meet at the last sample
            x2[-1, 0:3] = x1[-1, 0:3] + 0.05
        delta = float(rng.choice([0.1, 0.3, 0.6]))
        fine = continuous_separation(x1, x2, 0.1, substeps=20)
        got = first_continuous_conflict(x1, x2, 0.1, delta, substeps=20)
        if np.min(fine) >= delta:
            assert got is None, f"trial {trial}"
            found["none"] += 1
            continue
        first = int(np.argmax(fine < delta)) // 20
        assert got is not None and got[0] == first, f"trial {trial}: {got} vs {first}"
        assert got[1] == pytest.approx(float(np.min(fine)), abs=1e-12), f"trial {trial}"
        found["end" if first == 40 else "step"] += 1
    assert min(found.values()) > 0, found  # every branch exercised
    with pytest.raises(ValueError, match=r"shape \(N\+1, 6\)"):
        first_continuous_conflict(np.zeros((1, 6)), np.zeros((1, 6)), 0.1, 0.1)


def test_the_batched_check_gives_each_trajectory_the_full_fine_checks_answer():
    # One pass over several trajectories (a revision against every further peer) must
    # give each the first conflict step and minimum gap of the full fine check.
    rng = np.random.default_rng(5)
    found = {"none": 0, "step": 0, "end": 0}
    for trial in range(40):
        x1 = MODEL.simulate(
            np.r_[rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3)], rng.uniform(-5.9, 5.9, (40, 3))
        )
        xs = np.stack(
            [
                MODEL.simulate(
                    np.r_[rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3)],
                    rng.uniform(-5.9, 5.9, (40, 3)),
                )
                for _ in range(12)
            ]
        )
        xs[::5, -1, 0:3] = x1[-1, 0:3] + 0.05  # some that only meet at the last sample
        delta = float(rng.choice([0.1, 0.3, 0.6]))
        first, gap = first_continuous_conflicts(x1, xs, 0.1, delta, substeps=20)
        for j, x2 in enumerate(xs):
            fine = continuous_separation(x1, x2, 0.1, substeps=20)
            if np.min(fine) >= delta:
                assert first[j] == -1, f"trial {trial}, trajectory {j}"
                found["none"] += 1
                continue
            step = int(np.argmax(fine < delta)) // 20
            assert first[j] == step, f"trial {trial}, trajectory {j}: {first[j]} vs {step}"
            assert gap[j] == pytest.approx(float(np.min(fine)), abs=1e-12)
            found["end" if step == 40 else "step"] += 1
    assert min(found.values()) > 0, found  # every branch exercised
    with pytest.raises(ValueError, match="others must have shape"):
        first_continuous_conflicts(np.zeros((41, 6)), np.zeros((3, 40, 6)), 0.1, 0.1)
    with pytest.raises(ValueError, match="x1 must have shape"):
        first_continuous_conflicts(np.zeros((1, 6)), np.zeros((3, 1, 6)), 0.1, 0.1)


def test_segment_excursion_bounds_the_parabola_between_samples():
    rng = np.random.default_rng(4)
    bound = segment_excursion(MODEL.u_max, 0.1)
    assert bound == pytest.approx(5.9 * 0.01 / 4)
    s = np.linspace(0.0, 0.1, 201)
    worst = 0.0
    for _ in range(200):
        a = rng.uniform(-2 * 5.9, 2 * 5.9)
        v = rng.uniform(-4, 4)
        p = v * s + 0.5 * a * s * s
        chord = p[-1] * s / 0.1
        worst = max(worst, float(np.max(np.abs(p - chord))))
    assert worst <= bound + 1e-12
    assert worst > 0.8 * bound  # the bound is tight, not just safe


def test_bridging_removes_every_opposite_switch_and_nothing_else():
    case = _headon()
    d = greedy_decisions(case.z, DELTA)
    assert np.any(d[1:] == [opposite_face(f) for f in d[:-1]])  # greedy flips X_NEG -> X_POS
    b = bridge_opposite_faces(d, case.z, DELTA)
    assert not np.any(b[1:] == [opposite_face(f) for f in b[:-1]])
    changed = np.flatnonzero(b != d)
    assert changed.size == 1 and b[changed[0]] // 2 != d[changed[0]] // 2
    same = np.array([0, 0, 2, 2, 4, 3, 3, 5])  # no opposite switch: unchanged
    np.testing.assert_array_equal(bridge_opposite_faces(same, np.zeros((8, 3)), DELTA), same)


def test_paper_campc_passes_head_on_through_between_samples_segments_do_not():
    case = _headon()
    d = greedy_decisions(case.z, DELTA)
    r1, _, x1, x2 = _algorithm1(case, d, segment=False)
    # The paper's Algorithm 1 is satisfied (zero slack, every sample delta apart) ...
    assert r1.zero_slack
    assert np.min(separation_inf(x1[:, :3], x2[:, :3])) >= DELTA - 1e-9
    # ... while the two vehicles swap sides on x within one step, through each other.
    assert np.min(continuous_separation(x1, x2, 0.1)) < 0.5 * DELTA
    chk, _, _ = final_check(
        ConflictCase(case.x1, case.x2, case.rho1, case.rho2, DELTA, 0.1, between_samples=True),
        MODEL,
        r1.inputs,
        MODEL.plan_inputs(case.x2),
    )
    assert not chk.separated
    # Segment constraints with bridged decisions separate along the whole trajectory.
    b = bridge_opposite_faces(d, case.z, DELTA)
    s1, s2, y1, y2 = _algorithm1(case, b, segment=True)
    assert (s2 if s2 is not None else s1).zero_slack
    assert np.min(continuous_separation(y1, y2, 0.1)) >= DELTA - 1e-6


def test_segment_campc_without_slack_is_separated_between_samples():
    ss = generate("paper", 40, seed=5)
    checked = 0
    for i in range(40):
        case = ConflictCase(ss.x1[i], ss.x2[i], 0.15, 0.15, DELTA, 0.1)
        d = bridge_opposite_faces(greedy_decisions(case.z, DELTA), case.z, DELTA)
        r1, r2, x1, x2 = _algorithm1(case, d, segment=True)
        last = r2 if r2 is not None else r1
        if last.status.has_solution and last.zero_slack:
            checked += 1
            assert np.min(continuous_separation(x1, x2, 0.1)) >= DELTA - 1e-6, i
    assert checked >= 30


def test_case_rejects_a_non_bool_between_samples():
    with pytest.raises(ValueError, match="between_samples"):
        ConflictCase(np.zeros((3, 6)), np.ones((3, 6)), 0.1, 0.1, between_samples="yes")


def test_campc_keeps_apart_from_others_when_asked():
    # UAS 1 must give way to UAS 2 (the pair) and also keep clear of a third one that,
    # from step 10 on, flies 5 cm above its plan: with n_others it keeps both apart.
    case = _headon(rho=0.19)
    third = case.x1.copy()
    third[:, 2] += np.where(np.arange(case.n_steps + 1) < 10, 0.5, 0.05)
    d = bridge_opposite_faces(greedy_decisions(case.z, DELTA), case.z, DELTA)
    d_third = np.full(case.n_steps + 1, 5)  # UAS 1 below the third one (Z_NEG)
    cfg = CampcConfig.smooth(segment_separation=True)  # stays near the plan unless told
    plain = CampcSolver(MODEL, case.n_steps, -1, config=cfg)
    multi = CampcSolver(MODEL, case.n_steps, -1, config=cfg, n_others=2)
    r0 = plain.solve(case.x1, case.x2, case.rho1, d, DELTA)
    r1 = multi.solve(case.x1, case.x2, case.rho1, d, DELTA, [(third, d_third)])
    assert r0.zero_slack and r1.zero_slack
    near0 = np.min(separation_inf(r0.states[10:, :3], third[10:, :3]))
    near1 = np.min(separation_inf(r1.states[10:, :3], third[10:, :3]))
    assert near0 < DELTA <= near1 + 1e-6 and r1.others_slack <= 1e-9
    # Unused room changes nothing; too many others is an error naming the argument.
    r2 = multi.solve(case.x1, case.x2, case.rho1, d, DELTA)
    assert r2.slack == pytest.approx(r0.slack, abs=1e-9)
    with pytest.raises(ValueError, match="others"):
        plain.solve(case.x1, case.x2, case.rho1, d, DELTA, [(third, d_third)])


def test_further_peers_can_weigh_less_than_the_conflict_peer():
    # A hovering UAS must pass below its conflict peer (5 cm above it) while two further
    # UAS, 4-5 cm below it, ask it to stay above them: both cannot hold. Weighed as much
    # as the peer, the two further slacks outvote the pair's and the UAS climbs into the
    # peer; weighed 0.3 each (the high's CA-MPC_2 in the protocol) it keeps the pair apart
    # and leaves the slack to the further ones.
    n = 40
    hover = np.zeros((n + 1, 6))
    hover[:, 2] = 1.0
    peer, low1, low2 = hover.copy(), hover.copy(), hover.copy()
    peer[:, 2], low1[:, 2], low2[:, 2] = 1.05, 0.95, 0.96
    below, above = np.full(n + 1, 5), np.full(n + 1, 4)  # Z_NEG, Z_POS
    others = [(low1[:, :3], above), (low2[:, :3], above)]
    results = {}
    for w in (OTHERS_WEIGHT, 0.3):
        solver = CampcSolver(MODEL, n, -1, config=CampcConfig.smooth(others_weight=w), n_others=2)
        results[w] = solver.solve(hover, peer, 0.1, below, DELTA, others)
    equal, light = results[OTHERS_WEIGHT], results[0.3]
    assert OTHERS_WEIGHT == 1.0
    assert equal.status.has_solution and light.status.has_solution
    assert light.slack < 0.05 * equal.slack and light.others_slack > equal.others_slack
    assert light.states[-1, 2] <= 0.95 + 1e-6 and equal.states[-1, 2] >= 1.05 - 1e-6
    with pytest.raises(ValueError, match="others_weight must be finite and > 0, got 0.0"):
        CampcConfig(others_weight=0.0)
