"""Subcommands of ``./l2f`` (the bash front end sets up the venv, the build and the environment).

Each subcommand's implementation lives in the package that owns it and is imported only when
that subcommand runs, so ``./l2f --help`` stays fast and needs no ROS environment.
"""

from __future__ import annotations

import argparse
import importlib
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# name -> (module, one-line help). The module's main(argv) -> int does the work.
DELEGATED = {
    "eval": ("l2f_deconflict.eval_cli", "run a conflict-resolution pipeline over a scenario file"),
    "scenarios": ("l2f_deconflict.scenarios_cli", "generate a conflict scenario set (.npz)"),
    "dataset": ("l2f_deconflict.dataset_cli", "MILP-labelled data set for the LSTM"),
    "train": ("l2f_deconflict.train_cli", "train the LSTM conflict-resolution policy"),
    "plan": ("l2f_planner.plan_cli", "plan every UAS of a mission file into a plan file (.npz)"),
    "sim": ("l2f_sim.sim_cli", "fly a scenario closed loop in PyBullet over DDS, with a bag"),
    "fleet": ("l2f_sim.lockstep.cli", "fly a fleet in process, in lockstep, with its methods"),
    "bag": ("l2f_sim.bag_cli", "a recorded bag: ./l2f bag {analyze,replay,recover} BAG"),
    "demo": ("l2f_tools.demo", "the main job: run the most complete closed loop that exists"),
    "results": ("l2f_tools.results_doc", "write docs/results.md from the benchmarks' JSON"),
    "params": ("l2f_sim.parameter_docs", "docs/parameters.md from the parameter tables (--check)"),
    "keys": ("l2f_core.trust.keys_cli", "the fleet keystore: ./l2f keys {init,revoke} DIR --uas"),
}

PYTEST_NO_TESTS = 5


QUICK_MARKERS = "not system and not slow and not fleet"
"""The unit tier of ``./l2f test --quick``: no DDS processes, no long or fleet runs."""


def _pytest(args: list[str], env: dict | None = None, label: str = "") -> int:
    cmd = [sys.executable, "-m", "pytest", *args]
    print(f"[l2f test] {label}pytest {' '.join(args)}".rstrip(), flush=True)
    code = subprocess.call(cmd, cwd=ROOT, env=env)
    if code == PYTEST_NO_TESTS:
        print("[l2f test] error: pytest collected no tests; that counts as a failure.")
        return 1
    return code


IN_PROCESS = "not system and not nodes and not slow"
"""Tests that run in this process alone: the first phase of the suite."""
OUT_OF_PROCESS = "system or nodes or slow"
"""Tests that start DDS processes or nodes, or run long: the second phase, on idle cores."""


def _run_test(argv: list[str]) -> int:
    """Ruff, then pytest; the whole suite reruns its fleet tier on the narrowed arithmetic.

    ``--quick``: only the unit tier (:data:`QUICK_MARKERS`). Other arguments go to pytest;
    with none, the whole suite runs (:func:`_run_suite`), and the in-process fleet tests
    (marker ``fleet``) run a second time with numpy's and OpenBLAS's dispatch narrowed
    (:mod:`l2f_tools.arithmetic`): a verdict that changes between the two arithmetic
    paths fails the suite.
    """
    quick = "--quick" in argv
    args = [a for a in argv if a != "--quick"]
    ruff = [sys.executable, "-m", "ruff", "check", str(ROOT)]
    print("[l2f test] " + " ".join(ruff[2:]), flush=True)
    if subprocess.call(ruff, cwd=ROOT) != 0:
        print("[l2f test] ruff found problems (above); fix them or run 'ruff check --fix'.")
        return 1
    if quick:
        return _pytest(["-m", QUICK_MARKERS, *args])
    if args:
        return _pytest(args)
    return _run_suite()


def _run_suite() -> int:
    """The in-process tier beside the narrowed fleet tier (one core each), then the rest.

    Nothing in the in-process tier depends on wall-clock time, so the two share the cores;
    the DDS, node and long tests then run alone, as their real-time checks need. The
    narrowed run's output is shown once it ends.
    """
    from l2f_tools.arithmetic import NARROWED_ENV

    narrowed = " ".join(f"{k}={v}" for k, v in NARROWED_ENV.items())
    with tempfile.TemporaryDirectory(prefix="l2f-test-") as tmp:
        log = Path(tmp) / "narrowed.log"
        fleet_args = ["-m", "fleet", "-p", "no:cacheprovider", f"--basetemp={tmp}/narrowed"]
        print(f"[l2f test] {narrowed} pytest {' '.join(fleet_args)} (beside)", flush=True)
        with log.open("w") as out:
            fleet = subprocess.Popen(
                [sys.executable, "-m", "pytest", *fleet_args],
                cwd=ROOT,
                env={**os.environ, **NARROWED_ENV},
                stdout=out,
                stderr=subprocess.STDOUT,
            )
            in_args = ["-m", IN_PROCESS, "-p", "no:cacheprovider", f"--basetemp={tmp}/in"]
            try:
                code = _pytest(in_args)
            finally:
                fleet_code = fleet.wait()
        print(f"[l2f test] the narrowed fleet tier ({narrowed}):", flush=True)
        print(log.read_text(errors="replace"), end="", flush=True)
    if fleet_code != 0:
        print(
            "[l2f test] error: the fleet tier failed on the narrowed path (above): a fleet "
            "verdict that depends on rounding is not a property."
        )
    later = _pytest(["-m", OUT_OF_PROCESS])
    return code or fleet_code or later


def _run_env(_argv: list[str]) -> int:
    """Print the environment as shell exports, for ``eval "$(./l2f env)"``."""
    keys = [
        "VIRTUAL_ENV",
        "PATH",
        "PYTHONPATH",
        "LD_LIBRARY_PATH",
        "AMENT_PREFIX_PATH",
        "CMAKE_PREFIX_PATH",
        "COLCON_PREFIX_PATH",
        "ROS_AUTOMATIC_DISCOVERY_RANGE",
        "RMW_IMPLEMENTATION",
        "L2F_ROOT",
    ]
    for key in keys:
        if key in os.environ:
            value = os.environ[key].replace("'", "'\\''")
            print(f"export {key}='{value}'")
    return 0


def _run_bench(argv: list[str]) -> int:
    """Run benchmarks/bench_NAME.py with the remaining arguments."""
    names = sorted(p.stem[len("bench_") :] for p in (ROOT / "benchmarks").glob("bench_*.py"))
    if not argv or argv[0] not in names:
        unknown = f"unknown benchmark {argv[0]!r}; " if argv else ""
        print(f"usage: ./l2f bench NAME [args]; {unknown}NAME is one of: {', '.join(names)}")
        return 2
    script = ROOT / "benchmarks" / f"bench_{argv[0]}.py"
    return subprocess.call([sys.executable, str(script), *argv[1:]], cwd=ROOT)


LOCAL = {
    "test": (_run_test, "ruff + the whole pytest suite; --quick: the unit tier only"),
    "env": (_run_env, 'print the environment as shell exports: eval "$(./l2f env)"'),
    "bench": (_run_bench, "run a benchmark: ./l2f bench NAME [args]"),
}


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="./l2f",
        description="Learning-to-Fly: onboard UAS deconfliction on ROS 2 Jazzy.",
        epilog="Run './l2f COMMAND --help' for a command's own options.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (_, text) in {**LOCAL, **DELEGATED}.items():
        sub.add_parser(name, help=text, add_help=False)
    return parser


class _PipeSafeStdout:
    """``sys.stdout`` that goes on into /dev/null once its reader has gone.

    ``./l2f sim ... | head`` closes the pipe after a line; the next print raised
    ``BrokenPipeError`` in the middle of the flight, which then stopped with no report.
    """

    def __init__(self, stream) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._to_devnull()
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._to_devnull()

    def _to_devnull(self) -> None:
        # The stream's buffer keeps what failed; with /dev/null on its descriptor the next
        # flush (at the latest the interpreter's at exit) succeeds.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, self._stream.fileno())
        os.close(devnull)

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


def main(argv: list[str] | None = None) -> int:
    """Dispatch ``./l2f COMMAND [args]``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not isinstance(sys.stdout, _PipeSafeStdout):
        sys.stdout = _PipeSafeStdout(sys.stdout)
    parser = _parser()
    if not argv or argv[0] in ("-h", "--help", "help"):
        parser.print_help()
        return 0
    command, rest = argv[0], argv[1:]
    if command in LOCAL:
        return LOCAL[command][0](rest)
    if command not in DELEGATED:
        known = ", ".join(sorted({*LOCAL, *DELEGATED}))
        print(f"./l2f: unknown command {command!r}; commands: {known}", file=sys.stderr)
        return 2
    module_name = DELEGATED[command][0]
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        print(
            f"./l2f {command}: cannot import {module_name} ({exc}); the environment looks "
            "broken: remove .venv/ and ros2_ws/{build,install}/ and run ./l2f again.",
            file=sys.stderr,
        )
        return 3
    return int(module.main(rest) or 0)


if __name__ == "__main__":
    sys.exit(main())
