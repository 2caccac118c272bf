"""Fly-by-logic optimiser: satisfies the case study, reports unsatisfiable missions, flyable."""

from pathlib import Path

import numpy as np
import pytest

from l2f_core.model import DoubleIntegrator
from l2f_planner.fleet import PlanningMode, plan_centralised, plan_independent
from l2f_planner.fly_by_logic import (
    DetourMode,
    KinematicLimits,
    PlannerConfig,
    PlanStatus,
    _ranked_guesses,
    detour_guesses,
    first_guess,
    plan_uas,
    solve_fly_by_logic,
)
from l2f_planner.mission import load_mission
from l2f_planner.robustness import robustness
from l2f_planner.spline_map import WaypointSplineMap, waypoint_steps_for
from l2f_planner.stl import Box, InBox

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


@pytest.fixture(scope="module")
def case_study():
    return load_mission(MISSIONS / "case_study_4uas.yaml")


@pytest.fixture(scope="module")
def independent_case_study(case_study):
    # the real thing: two worker processes
    return plan_independent(case_study, seed=0, workers=2)


def assert_flyable(positions, velocities, limits=None, dt=0.1):
    limits = limits or KinematicLimits()
    assert np.abs(velocities).max() <= limits.v_max + 1e-9
    u = np.diff(velocities, axis=-2) / dt  # inputs of a UAS that keeps its plan
    assert np.abs(u).max() <= limits.a_max + 1e-9
    model = DoubleIntegrator(dt=dt)
    x = np.concatenate([positions, velocities], axis=-1)
    replay = model.replay_plan(x)
    # a min-jerk curve sampled at dt is not exactly ZOH-reachable: millimetres of drift
    assert np.abs(replay[..., :3] - positions).max() < 5e-3


def test_case_study_independent_plans_meet_assumption1(case_study, independent_case_study):
    plan = independent_case_study
    assert plan.mode is PlanningMode.INDEPENDENT
    assert all(s is PlanStatus.SATISFIED for s in plan.statuses)
    assert np.all(plan.rho >= case_study.delta / 2), plan.rho
    assert plan.meets_assumption1().all()
    for j, u in enumerate(case_study.uas):  # the reported rho is the exact robustness
        assert plan.rho[j] == pytest.approx(robustness(u.formula, plan.positions[j]))
    assert_flyable(plan.positions, plan.velocities)


def test_pool_and_in_process_planning_agree(case_study, independent_case_study):
    serial = plan_independent(case_study, seed=0, workers=1)
    np.testing.assert_allclose(serial.positions, independent_case_study.positions, atol=1e-9)
    assert serial.conflicts == independent_case_study.conflicts


def test_case_study_centralised_plan_is_separated(case_study):
    plan = plan_centralised(case_study, seed=0)
    assert plan.mode is PlanningMode.CENTRALISED
    assert plan.rho_mission > 0
    assert np.all(plan.rho >= case_study.delta / 2), plan.rho
    assert plan.conflicts == ()
    assert plan.min_separation_m >= case_study.delta
    assert plan.rho_mission == pytest.approx(
        robustness(case_study.joint_formula(), plan.positions)
    )
    assert_flyable(plan.positions, plan.velocities)


@pytest.mark.parametrize("name", ["headon_2uas", "crossing_2uas"])
def test_independent_plans_conflict_centralised_do_not(name):
    m = load_mission(MISSIONS / f"{name}.yaml")
    ind = plan_independent(m, seed=0, workers=1)
    assert ind.all_satisfied and np.all(ind.rho >= m.delta / 2)
    assert ind.conflicts == ((1, 2),)
    assert ind.rho_mission < 0  # separation violated
    cen = plan_centralised(m, seed=0)
    assert cen.all_satisfied and cen.conflicts == () and cen.rho_mission > 0
    assert_flyable(cen.positions, cen.velocities)


def test_unreachable_goal_is_reported_not_raised():
    far = Box((20.0, -0.2, 0.8), (20.4, 0.2, 1.2))  # 20 m away, at most 8 m in 4 s
    r = plan_uas(InBox(far).eventually(0, 40), (0.0, 0.0, 1.0), n_steps=40, dt=0.1, seed=0)
    assert r.status is PlanStatus.NOT_SATISFIED
    assert r.rho < 0
    assert not r.meets_assumption1(0.1)
    # the plan still heads for the goal as fast as the limits allow: |v_x| saturates, and it
    # brakes to rest at the end (at most 8 m in 4 s at v_max; about 5.8 m with the stop)
    assert np.abs(r.velocities[:, 0]).max() > 0.99 * 2.0
    assert r.positions[-1, 0] > 5.5
    assert_flyable(r.positions, r.velocities)


def test_contradictory_mission_has_negative_robustness():
    a = Box((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    b = Box((2.0, 0.0, 0.0), (3.0, 1.0, 1.0))
    f = InBox(a).always(0, 20) & InBox(b).eventually(0, 20)
    r = plan_uas(f, (0.5, 0.5, 0.5), n_steps=20, dt=0.1, seed=1)
    assert r.status is PlanStatus.NOT_SATISFIED
    # the exact optimum is -0.5 (move to x = 1.5 and stay); staying put scores -1.5. The
    # smooth objective's maximiser lies near, not at, the exact one.
    assert robustness(f, np.tile([0.5, 0.5, 0.5], (21, 1))) == pytest.approx(-1.5)
    assert -0.7 < r.rho < 0


def test_compiled_solver_is_reused_across_boxes_and_initial_states():
    cfg = PlannerConfig(n_starts=1, sharpness=9.5)  # a key no other test uses
    g1 = Box((1.3, -0.2, 0.8), (1.7, 0.2, 1.2))
    g2 = Box((-0.2, 1.3, 0.8), (0.2, 1.7, 1.2))
    r1 = plan_uas(InBox(g1).eventually(0, 30), (0, 0, 1), n_steps=30, dt=0.1, config=cfg)
    r2 = plan_uas(InBox(g2).eventually(0, 30), (0, 0.2, 1), n_steps=30, dt=0.1, config=cfg)
    assert r1.build_time_s > 0 and r2.build_time_s == 0.0
    assert r1.rho > 0.15 and r2.rho > 0.15  # both reach deep into their own goal
    assert g2.signed_distance(r2.positions).max() == pytest.approx(r2.rho)


def test_tighter_limits_are_respected():
    lim = KinematicLimits(v_max=0.8, a_max=2.0)
    g = Box((1.3, -0.2, 0.8), (1.7, 0.2, 1.2))
    r = plan_uas(InBox(g).eventually(0, 40), (0, 0, 1), n_steps=40, dt=0.1, limits=lim)
    assert_flyable(r.positions, r.velocities, limits=lim)
    assert r.status is PlanStatus.SATISFIED


def test_bad_inputs_raise_value_error():
    g = InBox(Box((1, 1, 1), (2, 2, 2))).eventually(0, 10)
    with pytest.raises(ValueError, match="initial_states"):
        solve_fly_by_logic(g, np.zeros((1, 4, 3)), n_steps=10, dt=0.1)
    with pytest.raises(ValueError, match="exceeds n_steps"):
        solve_fly_by_logic(g, np.zeros((1, 2, 3)), n_steps=5, dt=0.1)
    with pytest.raises(ValueError, match="initial velocity"):
        plan_uas(g, (0, 0, 0), (3.0, 0, 0), n_steps=10, dt=0.1)
    with pytest.raises(ValueError, match="waypoint_period_s"):
        plan_uas(g, (0, 0, 0), n_steps=10, dt=0.1, config=PlannerConfig(waypoint_period_s=0.25))
    with pytest.raises(ValueError, match="n_starts"):
        PlannerConfig(n_starts=0)


def test_corollary1_on_the_planned_tubes(case_study, independent_case_study):
    # Any trajectory within each plan's tube (inf-norm < rho at every step) meets phi_j.
    rng = np.random.default_rng(0)
    plan = independent_case_study
    for j, u in enumerate(case_study.uas):
        rho = plan.rho[j]
        e = rng.uniform(-1.0, 1.0, size=(300,) + plan.positions[j].shape)
        e[:150] = np.sign(e[:150])  # on the tube's surface
        moved = plan.positions[j] + 0.999 * rho * e
        r = robustness(u.formula, moved[:, None])
        assert np.all(r > 0)
        assert np.all(np.abs(r - rho) <= 0.999 * rho + 1e-12)  # 1-Lipschitz in the inf-norm


def test_plain_multistart_runs_every_start_and_keeps_the_best():
    g = InBox(Box((1.3, -0.2, 0.8), (1.7, 0.2, 1.2))).eventually(0, 30)
    plain = PlannerConfig(n_starts=3, n_candidates=0)
    r = plan_uas(g, (0, 0, 1), n_steps=30, dt=0.1, config=plain, seed=4)
    assert r.starts_run == 3 and r.total_iterations >= r.iterations
    for k in range(3):  # no single start beats the reported best by more than the tie margin
        one = plan_uas(
            g,
            (0, 0, 1),
            n_steps=30,
            dt=0.1,
            seed=4,
            config=PlannerConfig(n_starts=k + 1, n_candidates=0),
        )
        assert one.rho <= r.rho + plain.tie_tolerance_m
    early = plan_uas(
        g, (0, 0, 1), n_steps=30, dt=0.1, seed=4, config=PlannerConfig(n_starts=3, stop_rho=0.05)
    )
    assert early.starts_run == 1 and early.rho >= 0.05


def test_case_study_plans_end_at_rest_in_their_goals(case_study, independent_case_study):
    plan = independent_case_study
    np.testing.assert_allclose(plan.velocities[:, -1], 0.0, atol=1e-9)
    np.testing.assert_allclose(plan.accelerations[:, -1], 0.0, atol=1e-9)
    # stopping within the 4 s keeps the deconfliction model's limits, on the model's inputs
    # and on the spline's own acceleration
    assert_flyable(plan.positions, plan.velocities)
    assert np.abs(plan.accelerations).max() <= case_study.limits.a_max + 1e-9
    # a UAS that keeps its last setpoint after the plan hovers inside its goal
    hold = 20
    p = np.concatenate([plan.positions, np.repeat(plan.positions[:, -1:], hold, axis=1)], 1)
    v = np.concatenate([plan.velocities, np.zeros((len(p), hold, 3))], axis=1)
    assert_flyable(p, v)
    for j, u in enumerate(case_study.uas):
        goal = u.formula.args[0].arg.box  # F_[0,4] (p in goal_j) & ...
        assert goal.signed_distance(p[j, -hold - 1 :]).min() > 0.5 * case_study.delta
    # the free-end spline of the same mission flies on through its goal
    free = plan_uas(
        case_study.uas[0].formula,
        case_study.uas[0].position0,
        n_steps=case_study.n_steps,
        dt=case_study.dt,
        config=PlannerConfig(end_at_rest=False, stop_rho=0.05),
    )
    assert np.abs(free.velocities[-1]).max() > 0.1


def test_obstacle_detours_give_a_start_around_the_wall():
    wall = Box((-0.1, -1.0, 0.0), (0.1, 1.0, 1.8))
    goal = Box((1.3, -0.2, 0.8), (1.7, 0.2, 1.2))
    f = InBox(goal).eventually(0, 40) & (~InBox(wall)).always(0, 40)
    spline = WaypointSplineMap.build(0.1, waypoint_steps_for(40, 10), end_at_rest=True)
    s0 = np.array([[-1.5, 0.0, 1.0], [0, 0, 0], [0, 0, 0]])
    base = first_guess(f, 0, s0, spline)
    assert robustness(f, spline.sample(base, s0)[0]) < 0  # straight through the wall
    detours = detour_guesses(f, 0, base, s0, spline, margin=0.25)
    assert len(detours) == 6  # one per face of the wall
    rho = [robustness(f, spline.sample(g, s0)[0]) for g in detours]
    assert max(rho) > 0.05  # over the top or round a side
    # and the optimiser started from the best guess needs one start only
    ranked = PlannerConfig(stop_rho=0.05, detours=DetourMode.RANKED)
    r = plan_uas(f, s0[0], n_steps=40, dt=0.1, config=ranked)
    assert r.status is PlanStatus.SATISFIED and r.starts_run == 1 and r.rho >= 0.05


@pytest.mark.parametrize("mode", list(DetourMode))
def test_detour_modes_order_the_starts(mode):
    wall = Box((-0.1, -1.0, 0.0), (0.1, 1.0, 1.8))
    goal = Box((1.3, -0.2, 0.8), (1.7, 0.2, 1.2))
    f = InBox(goal).eventually(0, 40) & (~InBox(wall)).always(0, 40)
    spline = WaypointSplineMap.build(0.1, waypoint_steps_for(40, 10), end_at_rest=True)
    s0 = np.array([[[-1.5, 0.0, 1.0], [0, 0, 0], [0, 0, 0]]])
    base = first_guess(f, 0, s0[0], spline)[None]
    detours = detour_guesses(f, 0, base[0], s0[0], spline, margin=0.25)
    cfg = PlannerConfig(n_starts=3, detours=mode)
    rngs = [np.random.default_rng([0, 0])]
    starts = _ranked_guesses(f, base, s0, spline, rngs, cfg)
    assert len(starts) == 3
    is_detour = [any(np.allclose(g[0], d) for d in detours) for g in starts]
    if mode is DetourMode.OFF:
        assert not any(is_detour)
    elif mode is DetourMode.FALLBACK:  # the best plain guess first, the best detour second
        assert is_detour == [False, True, False]
    else:  # ranked: a detour clears the wall, the straight guesses do not
        assert is_detour[0]
    with pytest.raises(ValueError, match="detours"):
        PlannerConfig(detours="ranked")
