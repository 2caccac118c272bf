"""``l2f bag analyze|replay|recover BAG``: metrics of a run, its replay over DDS, or a repair.

* ``analyze BAG [--delta D] [--mission FILE] [--out JSON]`` prints the metrics of
  :mod:`l2f_sim.analysis`, writes them as JSON (default ``BAG/../analysis.json``) and the
  figure of :mod:`l2f_sim.analysis_plot` beside it (same name, ``.png``).
* ``replay BAG [--rate R] [--topics T ...] [--wait-subscribers N] [--wait-timeout S]``
  republishes every message over DDS on the current ROS domain with its recorded timing
  (divided by ``--rate``), optionally waiting first until every topic has N subscribers.
* ``recover BAG [--out DIR]`` writes a readable bag (default ``BAG-recovered``) from one
  whose recorder died before closing it (every chunk flushed to disk, about one a second).

Exit status: 0 done, 1 replay found no subscribers in time (``--wait-subscribers``), 2
invalid input. Run as ``python -m l2f_sim.bag_cli``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="l2f bag", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="action", required=True)
    a = sub.add_parser("analyze", help="metrics of a run's bag")
    a.add_argument("bag", type=Path)
    a.add_argument("--delta", type=float, default=None, help="separation [m] (default: run's)")
    a.add_argument("--mission", type=Path, default=None, help="mission file for robustness")
    a.add_argument("--out", type=Path, default=None, help="JSON to write")
    c = sub.add_parser("recover", help="a readable bag from one whose recorder crashed")
    c.add_argument("bag", type=Path)
    c.add_argument("--out", type=Path, default=None, help="new bag (default BAG-recovered)")
    r = sub.add_parser("replay", help="republish a bag over DDS")
    r.add_argument("bag", type=Path)
    r.add_argument("--rate", type=float, default=1.0, help="replay speed factor (2: twice)")
    r.add_argument("--topics", nargs="+", default=None, help="only these topics")
    r.add_argument(
        "--wait-subscribers",
        type=int,
        default=0,
        help="first wait until every topic has this many subscribers",
    )
    r.add_argument("--wait-timeout", type=float, default=10.0, help="[s]")
    return p


def _check_bag(path: Path) -> None:
    if not (path / "metadata.yaml").is_file():
        raise ValueError(f"{path} is not a rosbag2 directory (no metadata.yaml)")


def recover(args) -> int:
    """``recover``: rewrite the complete chunks of an unclosed bag."""
    from l2f_sim.bag import recover_bag

    out = args.out if args.out is not None else args.bag.with_name(args.bag.name + "-recovered")
    counts = recover_bag(args.bag, out)
    print(f"recovered {sum(counts.values())} messages on {len(counts)} topics into {out}")
    return 0


def analyze(args) -> int:
    """``analyze``: print and write the metrics."""
    from l2f_sim.analysis import analyze_bag, format_metrics
    from l2f_sim.analysis_plot import plot_run

    metrics = analyze_bag(args.bag, delta=args.delta, mission=args.mission)
    out = args.out if args.out is not None else args.bag.parent / "analysis.json"
    out.write_text(json.dumps(metrics.to_dict(), indent=2))
    png = plot_run(out.with_suffix(".png"), args.bag, metrics.delta)
    print(format_metrics(metrics))
    print(png)
    print(out)
    return 0


def replay(args) -> int:
    """``replay``: republish over DDS."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from l2f_sim.bag import changed_definitions
    from l2f_sim.nodes.bag_player import BagPlayer

    if not args.rate > 0:
        raise ValueError(f"--rate must be > 0, got {args.rate}")
    for msgtype in changed_definitions(args.bag):
        print(
            f"l2f bag replay: warning: {args.bag} holds {msgtype} as recorded by another "
            "version of its definition; subscribers built on the installed one cannot "
            "decode those messages",
            file=sys.stderr,
        )
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    player = None
    try:
        player = BagPlayer(args.bag, args.topics, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(player)
        if args.wait_subscribers > 0:
            lacking = player.wait_for_subscribers(
                executor, args.wait_subscribers, args.wait_timeout
            )
            if lacking:
                print(
                    f"l2f bag replay: no {args.wait_subscribers} subscriber(s) within "
                    f"{args.wait_timeout} s on {lacking}",
                    file=sys.stderr,
                )
                return 1
        count = player.play(executor, args.rate)
        end = time.monotonic() + 0.5  # let reliable deliveries finish
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        print(
            f"replayed {count} messages on {len(player.topics)} topics at rate "
            f"{args.rate:g}: {player.sent}"
        )
    except KeyboardInterrupt:
        print("l2f bag replay: interrupted", file=sys.stderr)
    finally:
        if player is not None:
            player.destroy_node()
        context.try_shutdown()
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run ``l2f bag``; returns the exit status (see the module docstring)."""
    args = _parser().parse_args(argv)
    try:
        if args.action == "recover":
            return recover(args)
        _check_bag(args.bag)
        return analyze(args) if args.action == "analyze" else replay(args)
    except (OSError, ValueError) as exc:
        print(f"l2f bag {args.action}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
