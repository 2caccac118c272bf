"""``l2f plan MISSION.yaml --out PLAN.npz [--centralised] [--seed S] [--plot PNG]``.

Plans every UAS of a mission file (independently, in parallel worker processes, unless
``--centralised`` asks for the joint Fly-by-logic plan with separation terms), writes the
plan file of ``docs/file-formats.md`` and prints one line per UAS.

Exit status: 0 when every UAS meets its mission (rho > 0) and, with ``--centralised``,
the joint mission (separation included) holds; 1 when the plan file was written but that
is not so (the negative rho and the status say which); 2 on invalid input (the message
names the offending entry). Run as ``python -m l2f_planner.plan_cli``.
"""

from __future__ import annotations

import argparse
import sys

import yaml

from l2f_planner.fleet import plan_centralised, plan_independent
from l2f_planner.fly_by_logic import PlannerConfig
from l2f_planner.mission import load_mission, resolve_mission_file
from l2f_planner.plan_file import plan_arrays, write_plan


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="l2f plan", description=__doc__.splitlines()[0])
    p.add_argument("mission", help="mission YAML file, or a shipped mission's name")
    p.add_argument("--out", required=True, help="plan file to write (.npz)")
    p.add_argument(
        "--centralised",
        action="store_true",
        help="plan all UAS jointly with pairwise separation (Fly-by-logic)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the optimiser's starts")
    p.add_argument("--plot", default=None, help="also save a 3D figure (PNG)")
    p.add_argument(
        "--starts", type=int, default=PlannerConfig.n_starts, help="optimiser starts per problem"
    )
    p.add_argument(
        "--workers", type=int, default=2, help="worker processes for independent planning"
    )
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the command; returns the exit status (see the module docstring)."""
    args = _parser().parse_args(argv)
    try:
        path = resolve_mission_file(args.mission)  # a file, or a shipped mission's name
        mission = load_mission(path)
        document = yaml.safe_load(path.read_text())  # kept in the plan file
        config = PlannerConfig(n_starts=args.starts)
        if args.workers < 1:
            raise ValueError(f"--workers must be >= 1, got {args.workers}")
    except (OSError, ValueError) as exc:
        print(f"l2f plan: error: {exc}", file=sys.stderr)
        return 2
    if args.centralised:
        plan = plan_centralised(mission, config, seed=args.seed)
    else:
        plan = plan_independent(
            mission, config, seed=args.seed, workers=min(args.workers, len(mission.uas))
        )
    out = write_plan(args.out, plan_arrays(plan, mission.name, args.seed, document))
    print(
        f"{mission.name}: {plan.mode.value} plan of {len(mission.uas)} UAS, "
        f"N={mission.n_steps}, dt={mission.dt:g} s"
    )
    print(f"{'uas':>4} {'status':>14} {'rho [m]':>9} {'>=delta/2':>9} {'time [ms]':>9}")
    tube_ok = plan.meets_assumption1()
    for j, uid in enumerate(plan.uas_ids):
        print(
            f"{uid:>4} {plan.statuses[j].value:>14} {plan.rho[j]:>9.4f} "
            f"{'yes' if tube_ok[j] else 'NO':>9} {1e3 * plan.plan_time_s[j]:>9.1f}"
        )
    conflicts = ", ".join(f"{a}-{b}" for a, b in plan.conflicts) or "none"
    print(
        f"joint robustness (every mission and separation) {plan.rho_mission:.4f} m; conflicts "
        f"(delta={mission.delta:g} m):"
        f" {conflicts}; min separation {plan.min_separation_m:.3f} m"
    )
    if args.plot:
        from l2f_planner.plot import plot_plan  # matplotlib only when asked

        print(f"figure: {plot_plan(mission, plan, args.plot)}")
    print(out)
    ok = plan.all_satisfied and (not args.centralised or plan.rho_mission > 0)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
