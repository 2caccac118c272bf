"""Start ROS 2 node executables as separate processes, the way ``ros2 run`` would, and stop them.

An executable is resolved through the ament index exactly like ``ros2 run PKG EXE``:
``<prefix of PKG>/lib/PKG/EXE``. Each process gets its own process group, so stopping it
(SIGINT, then SIGTERM, then SIGKILL after grace periods) also stops anything it started;
:class:`ProcessGroup` stops every process it started, on exit, on Ctrl-C and when one of
them dies unexpectedly (``check()``), leaving no orphans.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_prefix

_PR_SET_PDEATHSIG = 1
try:  # looked up here, not in the forked child (no dynamic loading between fork and exec)
    _prctl = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True).prctl
except (OSError, AttributeError):  # not Linux: the parent's clean-up is all there is
    _prctl = None


def _die_with_parent(parent: int):
    """``preexec_fn``: SIGTERM this child when the launcher dies, even by SIGKILL (Linux).

    The children start detached from the terminal (``start_new_session``: a Ctrl-C reaches
    them through the launcher's orderly shutdown only); without this, a launcher killed
    outright would leave every node running. Linux ties the signal to the thread that started the
    child: start processes from a thread that lives as long as the group (the main one).
    """

    def arm() -> None:
        if _prctl is not None:
            _prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        if os.getppid() != parent:  # the launcher died before the line above
            os._exit(1)

    return arm


def resolve_executable(package: str, executable: str) -> Path:
    """Path of ``executable`` of ``package`` as ``ros2 run`` finds it.

    Raises
    ------
    ValueError
        If the package is not in the ament index or has no such executable.
    """
    try:
        prefix = Path(get_package_prefix(package))
    except PackageNotFoundError as exc:
        raise ValueError(f"package {package!r} is not in the ament index ({exc})") from exc
    path = prefix / "lib" / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise ValueError(f"package {package!r} has no executable {executable!r} at {path}")
    return path


@dataclass(frozen=True)
class NodeSpec:
    """One node process: ``ros2 run package executable --ros-args ...``.

    Attributes
    ----------
    package, executable : str
        What ``ros2 run`` would get.
    namespace : str
        Node namespace (``/uas_1``), empty for the root namespace.
    parameters : dict
        ``-p name:=value`` pairs (values rendered with ``str``; booleans lower-case).
    params_file : str
        Optional ``--params-file`` path.
    name : str
        Label for logs; defaults to ``namespace/executable``.
    arguments : tuple of str
        Arguments of the executable itself, before ``--ros-args``.
    required : bool
        The run cannot go on without it (a watcher stops everything when it exits). The
        conflict-resolution service is not required: without it the CA-MPC nodes fall
        back to a local policy.
    prefix : tuple of str
        Argv the node's command runs under, e.g. ``("ip", "netns", "exec", "uas1")`` for a
        network namespace of its own (a vehicle's computer) or ``("nice", "-n", "5")``; the
        command must exec the node, so that signals reach it.
    """

    package: str
    executable: str
    namespace: str = ""
    parameters: dict = field(default_factory=dict)
    params_file: str = ""
    name: str = ""
    required: bool = True
    arguments: tuple[str, ...] = ()
    prefix: tuple[str, ...] = ()

    @property
    def label(self) -> str:
        """Name used in logs and error messages."""
        return self.name or f"{self.namespace.strip('/') or 'root'}/{self.executable}"

    def command(self) -> list[str]:
        """Argv of the process."""
        argv = [
            *self.prefix,
            str(resolve_executable(self.package, self.executable)),
            *self.arguments,
        ]
        argv.append("--ros-args")
        if self.namespace:
            argv += ["-r", f"__ns:={self.namespace}"]
        if self.params_file:
            argv += ["--params-file", self.params_file]
        for key, value in self.parameters.items():
            text = str(value).lower() if isinstance(value, bool) else str(value)
            argv += ["-p", f"{key}:={text}"]
        return argv


class ProcessGroup:
    """Processes started together and stopped together (a context manager)."""

    def __init__(self, env: dict | None = None, log_dir: Path | None = None) -> None:
        self._env = dict(os.environ if env is None else env)
        self._log_dir = Path(log_dir) if log_dir else None
        self._procs: list[tuple[str, subprocess.Popen]] = []
        self._required: dict[str, bool] = {}

    def start(self, spec: NodeSpec) -> subprocess.Popen:
        """Start one node; its output goes to ``<log_dir>/<label>.log`` (or is discarded)."""
        out = subprocess.DEVNULL
        if self._log_dir is not None:
            self._log_dir.mkdir(parents=True, exist_ok=True)
            out = open(self._log_dir / (spec.label.replace("/", "_") + ".log"), "wb")  # noqa: SIM115
        proc = subprocess.Popen(
            spec.command(),
            env=self._env,
            stdout=out,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=_die_with_parent(os.getpid()),
        )
        if out is not subprocess.DEVNULL:
            out.close()
        self._procs.append((spec.label, proc))
        self._required[spec.label] = spec.required
        return proc

    def check(self, required_only: bool = False) -> list[tuple[str, int]]:
        """(label, exit code) of every process that has already exited.

        ``required_only``: only those whose :attr:`NodeSpec.required` is set.
        """
        return [
            (label, p.returncode)
            for label, p in self._procs
            if p.poll() is not None and (not required_only or self._required[label])
        ]

    def required(self, label: str) -> bool:
        """Whether the process started under ``label`` is required."""
        return self._required[label]

    @property
    def pids(self) -> list[int]:
        """Process ids of everything started."""
        return [p.pid for _, p in self._procs]

    @property
    def labelled_pids(self) -> dict[str, int]:
        """Label -> process id of everything started."""
        return {label: p.pid for label, p in self._procs}

    def stop(self, grace_s: float = 5.0) -> None:
        """SIGINT every process group, then SIGTERM, then SIGKILL what is left."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = [p for _, p in self._procs if p.poll() is None]
            if not alive:
                break
            for p in alive:
                try:
                    os.killpg(p.pid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + grace_s
            while time.monotonic() < deadline and any(p.poll() is None for p in alive):
                time.sleep(0.05)
        for _, p in self._procs:
            try:
                p.wait(timeout=1.0)
            except subprocess.TimeoutExpired:
                pass

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
