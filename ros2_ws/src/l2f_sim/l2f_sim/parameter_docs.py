"""``docs/parameters.md``: the parameter reference, generated from the nodes' tables.

``./l2f params --out docs/parameters.md`` writes it; ``--check`` exits 1
when the file differs from the tables (a test runs the same comparison). No rclpy here.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from l2f_core.params import ParamTable, ScenarioUse, tables_markdown
from l2f_deconflict.nodes.broadcast_parameters import BROADCAST_PARAMETERS
from l2f_deconflict.nodes.ca_mpc_parameters import CA_MPC_PARAMETERS
from l2f_deconflict.nodes.resolution_server_parameters import RESOLUTION_SERVER_PARAMETERS
from l2f_planner.nodes.planner_parameters import PLANNER_PARAMETERS
from l2f_sim.nodes.plan_follower_parameters import PLAN_FOLLOWER_PARAMETERS
from l2f_sim.nodes.recorder_parameters import BAG_RECORDER_PARAMETERS, VIZ_PARAMETERS
from l2f_sim.nodes.simulator_parameters import SIMULATOR_PARAMETERS
from l2f_sim.nodes.uas_host_parameters import UAS_HOST_PARAMETERS

TABLES = (
    CA_MPC_PARAMETERS,
    BROADCAST_PARAMETERS,
    RESOLUTION_SERVER_PARAMETERS,
    PLANNER_PARAMETERS,
    SIMULATOR_PARAMETERS,
    PLAN_FOLLOWER_PARAMETERS,
    BAG_RECORDER_PARAMETERS,
    VIZ_PARAMETERS,
    UAS_HOST_PARAMETERS,
)
"""Every node's table, in the order of the reference."""

DOC = Path(__file__).resolve().parents[4] / "docs" / "parameters.md"
"""The reference in the source tree."""

INTRO = """
# Node parameters

Generated from the parameter tables beside each node
(`./l2f params --out docs/parameters.md`); edit the tables, not this file.

Every parameter is declared with a descriptor, so `ros2 param describe <node> <name>` shows
its description, unit and range. A parameter marked *dynamic* may be set on a running node
(`ros2 param set`, the `rcl_interfaces` SetParameters service): the value is checked against
its range and takes effect at the node's next cycle, or the request is refused with a reason
naming the parameter and the value. Every other parameter is read-only once the node runs,
and setting it is refused. A value out of range at start stops the node with an error naming
the parameter.
"""


def _mapping_note(table: ParamTable) -> str:
    """Which rows a scenario file and the ``./l2f sim`` flags set (empty: none)."""
    always = [s.name for s in table.specs if s.scenario is ScenarioUse.ALWAYS]
    when_set = [s.name for s in table.specs if s.scenario is ScenarioUse.WHEN_SET]
    flags = [s.flag_name for s in table.specs if s.flag]
    lines = []
    if always or when_set:
        lines.append(
            "A scenario's `deconfliction` (and a vehicle's own `vehicles[i].deconfliction`) "
            "sets "
            + ", ".join(f"`{n}`" for n in always + when_set)
            + "; of these "
            + ", ".join(f"`{n}`" for n in always)
            + " reach the node with their default when the scenario leaves them out, the "
            "others only when it sets them."
        )
    if flags:
        lines.append(
            "`./l2f sim` sets " + ", ".join(f"`{f}`" for f in flags) + " over the scenario "
            "and over a parameter file given with `--ca-mpc-params` (whose keys must be "
            "this node's)."
        )
    return "\n\n".join(lines)


def render() -> str:
    """The whole reference as Markdown."""
    return tables_markdown(TABLES, INTRO, {t.node: _mapping_note(t) for t in TABLES})


def main(argv: list[str] | None = None) -> int:
    """Write (``--out``), compare (``--check``) or print the reference."""
    parser = argparse.ArgumentParser(prog="./l2f params")
    parser.add_argument("--out", type=Path, default=None, help="write the reference here")
    parser.add_argument(
        "--check", action="store_true", help=f"exit 1 when {DOC.name} is not up to date"
    )
    args = parser.parse_args(argv)
    text = render()
    if args.check:
        path = args.out or DOC
        if not path.is_file() or path.read_text() != text:
            print(f"{path} is out of date: run ./l2f params --out {path}")
            return 1
        return 0
    if args.out is None:
        sys.stdout.write(text)
    else:
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
