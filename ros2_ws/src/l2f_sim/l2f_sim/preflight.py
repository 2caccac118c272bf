"""Checks before a flight: what in a plan or the settings will keep conflicts unresolved.

Each check returns one line per finding, which ``./l2f sim`` prints as a warning before the
nodes start. No rclpy here.
"""

from __future__ import annotations

from pathlib import Path

from l2f_deconflict.nodes.ca_mpc_parameters import SERVICE_TIMEOUT_S

MILP_SECONDS = (0.086, 1.98)
"""The centralised MILP's time a conflict here, p50 and p99 [s] (Table 1 of ``./l2f eval``)."""


def slow_policy(policy: str, ca_mpc: dict) -> list[str]:
    """A line when ``policy`` cannot answer within the CA-MPC nodes' ``service_timeout_s``."""
    timeout = float(ca_mpc.get("service_timeout_s", SERVICE_TIMEOUT_S))
    if policy != "milp" or ca_mpc.get("decide_onboard") or timeout >= MILP_SECONDS[1]:
        return []
    share = "most" if timeout < MILP_SECONDS[0] else "the slower"
    return [
        f"policy milp: the MILP takes {MILP_SECONDS[0]:g} s a conflict at the median and "
        f"{MILP_SECONDS[1]:g} s at p99 here, against the CA-MPC nodes' service_timeout_s "
        f"{timeout:g} s: {share} conflicts will be decided by the fallback policy (its "
        "fallback_policy events say which); a longer service_timeout_s (--ca-mpc-params) "
        "holds the 10 Hz cycle as long"
    ]


def thin_tubes(plan_path: Path, delta: float, ca_mpc: dict, by_vehicle: dict) -> list[str]:
    """One line per UAS whose tube is too thin for the paper's Assumption 1 (rho >= delta/2).

    Checked as the CA-MPCs solve it: within ``rho - tube_margin`` of the plan, apart by
    ``delta + separation_margin``. Below half of that, two UAS on opposite edges of their
    tubes can still be closer than the separation, so a conflict may have no solution;
    with ``rho <= tube_margin`` the UAS cannot move aside at all (``rho <= 0``: its own
    plan does not meet its mission).
    """
    from l2f_planner.plan_file import read_plan

    plan = read_plan(plan_path)
    lines = []
    for uas, rho in zip(plan.uas_ids.tolist(), plan.rho.tolist(), strict=True):
        params = {**ca_mpc, **by_vehicle.get(uas, {})}
        tube = rho - float(params.get("tube_margin", 0.0))
        apart = delta + float(params.get("separation_margin", 0.0))
        if tube >= apart / 2.0 - 1e-12:
            continue
        why = (
            "its plan does not meet its mission and its tube is empty"
            if rho <= 0.0
            else "it cannot move aside"
            if tube <= 0.0
            else "a conflict with it may have no solution inside the tubes"
        )
        lines.append(
            f"the plan of uas {uas} has rho {rho:.3f} m: its CA-MPCs keep within "
            f"{max(tube, 0.0):.3f} m of it, less than half the {apart:.3f} m they separate by "
            f"(the paper's Assumption 1): {why}"
        )
    return lines


def plan_beyond_bounds(plan_path: Path, ca_mpc: dict, by_vehicle: dict) -> list[str]:
    """One line per UAS whose plan goes beyond its CA-MPC's ``v_max`` or ``u_max``.

    Its revisions must stay in those bounds and in the plan's tube at once, so near such
    steps its CA-MPCs are infeasible and it keeps its intended trajectory (the vehicle
    itself may still fly the plan).
    """
    from l2f_core.model import DoubleIntegrator, plan_peaks
    from l2f_planner.plan_file import read_plan

    plan = read_plan(plan_path)
    default = DoubleIntegrator()
    speeds, accels = plan_peaks(plan.velocities, plan.dt)
    lines = []
    for uas, speed, accel in zip(plan.uas_ids.tolist(), speeds, accels, strict=True):
        params = {**ca_mpc, **by_vehicle.get(uas, {})}
        v_max = float(params.get("v_max", default.v_max.min()))
        u_max = float(params.get("u_max", default.u_max.min()))
        if speed > v_max + 1e-6 or accel > u_max + 1e-6:
            lines.append(
                f"the plan of uas {uas} reaches |v| {speed:.2f} m/s and |a| {accel:.2f} m/s^2 "
                f"per axis against its CA-MPC's v_max {v_max:g} and u_max {u_max:g}: where it "
                "does, no revision keeps both the bounds and the tube, so its CA-MPCs fail "
                "and its conflicts can go unresolved (set v_max / u_max with --ca-mpc-params)"
            )
    return lines
