"""Setting up a ``./l2f sim`` run: its plan, its duration and every node's parameters.

Used by ``./l2f sim`` (:mod:`l2f_sim.sim_cli`), the multi-host runs and
``fleet.launch.py scenario:=...``. No rclpy here.
"""

from __future__ import annotations

import json
import os
import shutil
from datetime import UTC, datetime
from pathlib import Path

import yaml

from l2f_sim.scenario import Scenario


def default_out(name: str) -> Path:
    root = Path(os.environ.get("L2F_ROOT", Path.cwd()))
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    return root / "runs" / f"sim-{name}-{stamp}"


def plan_scenario(sc: Scenario, out: Path, seed: int = 0, starts: int | None = None) -> dict:
    """Plan file ``out/plan.npz`` and mission copy ``out/mission.yaml``; a summary."""
    from l2f_planner.plan_file import plan_mission_document, read_plan

    plan_path = out / "plan.npz"
    if sc.plan_path is not None:
        shutil.copyfile(sc.plan_path, plan_path)
        summary = {"source": str(sc.plan_path)}
    else:
        from l2f_planner.fleet import plan_independent
        from l2f_planner.fly_by_logic import PlannerConfig
        from l2f_planner.plan_file import plan_arrays, write_plan

        mission = sc.mission()
        doc = sc.mission_document_or_file()
        for u, v in zip(doc["uas"], sc.vehicles):  # the scenario's spawn states
            u["initial"] = {"position": list(v.position), "velocity": list(v.velocity)}
        (out / "mission.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
        config = PlannerConfig() if starts is None else PlannerConfig(n_starts=starts)
        plan = plan_independent(mission, config, seed=seed, workers=min(2, len(mission.uas)))
        write_plan(plan_path, plan_arrays(plan, mission.name, seed, doc))
        summary = {
            "source": "planned",
            "mission": mission.name,
            "statuses": [s.value for s in plan.statuses],
            "conflicts": [list(c) for c in plan.conflicts],
            "planned_min_separation_m": plan.min_separation_m,
            "wall_time_s": plan.wall_time_s,
        }
    pf = read_plan(plan_path)
    if sc.plan_path is not None and (doc := plan_mission_document(pf)) is not None:
        # The mission the plan file was made for: the flight's robustness.
        (out / "mission.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
        summary["mission"] = doc.get("name", sc.name)
    summary.update(
        uas_ids=pf.uas_ids.tolist(),
        rho_m=pf.rho.tolist(),
        dt=pf.dt,
        n_steps=int(pf.positions.shape[1] - 1),
    )
    return summary


def run_duration(sc: Scenario, plan: dict) -> float:
    """Simulated time of a run [s]: start delay, the plans' steps, settling."""
    return sc.timing.start_delay_s + plan["n_steps"] * plan["dt"] + sc.timing.settle_s


def simulator_params(
    sc: Scenario,
    duration_s: float,
    rtf: float,
    run_info: dict,
    wait_for_service: str = "",
    plan_subscribers: int = 0,
) -> dict:
    """The simulator node's parameters for a scenario (a ``--params-file`` mapping).

    ``wait_for_service``: a service the clock waits for at t=0 (empty: none).
    ``plan_subscribers``: the clock also waits until each UAS' plan topic has this many
    subscribers and as many of its nodes have reported that they hold the plan.
    """
    return {
        "/**": {
            "ros__parameters": {
                "vehicle_ids": [int(i) for i in sc.uas_ids],
                "initial_positions": [float(c) for v in sc.vehicles for c in v.position],
                "initial_yaws": [float(v.yaw) for v in sc.vehicles],
                "physics_hz": sc.rates.physics_hz,
                "control_hz": sc.rates.control_hz,
                "odom_rate_hz": sc.rates.odom_rate_hz,
                "clock_rate_hz": sc.rates.clock_rate_hz,
                "setpoint_hold": sc.rates.setpoint_hold,
                "estimate_jerk": sc.rates.estimate_jerk,
                "follow_intended": sc.rates.follow_intended,
                "track_intended": sc.rates.track_intended,
                "lateral_lead_s": (
                    -1.0 if sc.rates.lateral_lead_s is None else float(sc.rates.lateral_lead_s)
                ),
                "real_time_factor": float(rtf),
                "duration_s": float(duration_s),
                "wait_for_recorder": True,
                "wait_for_service": wait_for_service,
                "wait_plan_subscribers": int(plan_subscribers),
                "wait_plans_held": int(plan_subscribers),
                "run_info": json.dumps(run_info),
            }
        }
    }


def run_info_of(sc: Scenario, out: Path, deconflict: bool, policy: str) -> dict:
    """What the simulator records in its ``sim_started`` event (the bag's own metadata)."""
    mission_file = out / "mission.yaml"
    return {
        "scenario": sc.name,
        "delta": sc.delta,
        "deconfliction": deconflict,
        "policy": policy,
        "uas_ids": sc.uas_ids,
        # the mission travels in the bag, so that the bag alone gives the metrics
        "mission": yaml.safe_load(mission_file.read_text()) if mission_file.exists() else None,
    }


def run_node_specs(
    sc: Scenario,
    out: Path,
    duration: float,
    rtf: float,
    deconflict: bool,
    policy: str,
    ca_mpc: dict,
    run_info: dict,
    conflict_detection: bool = True,
    compose: bool = False,
    uas_per_host: int = 1,
    visualization: bool = True,
    vehicle_ca_mpc: dict | None = None,
) -> list:
    """Every node of a planned scenario run (``out/plan.npz``): simulator first.

    Writes the simulator's parameter file ``out/params/simulator.yaml`` (and those of
    hosts of several UAS with settings of their own). Used by ``./l2f sim`` (processes)
    and by ``fleet.launch.py scenario:=...`` (launch). ``vehicle_ca_mpc``: UAS id -> its
    CA-MPC parameters over ``ca_mpc``; None: the scenario's vehicles' own settings.
    """
    from l2f_sim.fleet import RESOLVE_SERVICE, FleetConfig, fleet_node_specs, simulator_node_spec

    params_dir = out / "params"
    params_dir.mkdir(exist_ok=True)
    sim_params = params_dir / "simulator.yaml"
    # Without deconfliction nobody asks the service; with it, flying before the LSTM is
    # loaded would turn the first decisions into fallbacks.
    service = RESOLVE_SERVICE if deconflict and conflict_detection else ""
    # Each UAS' setpoint source (CA-MPC or plan follower) and, with conflict detection, its
    # broadcast node need the latched plan before t = 0 (the visualisation is optional).
    plans = 1 + int(conflict_detection)
    sim_params.write_text(
        yaml.safe_dump(simulator_params(sc, duration, rtf, run_info, service, plans))
    )
    config = FleetConfig(
        policy=policy,
        delta=sc.delta,
        start_delay_s=sc.timing.start_delay_s,
        deconfliction=deconflict,
        follow_plans=True,
        use_sim_time=True,
        conflict_detection=conflict_detection,
        ca_mpc_parameters=ca_mpc,
        vehicle_parameters=sc.vehicle_ca_mpc_parameters()
        if vehicle_ca_mpc is None
        else vehicle_ca_mpc,
        visualization=visualization,
        compose_uas=compose,
        uas_per_host=uas_per_host,
        mission_file=str(out / "mission.yaml") if (out / "mission.yaml").is_file() else "",
    )
    return [simulator_node_spec(str(sim_params))] + fleet_node_specs(
        str(out / "plan.npz"), sc.uas_ids, config, params_dir
    )
