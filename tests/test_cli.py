"""./l2f as a user meets it: help, bad use, a broken environment."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _l2f(*args, env=None, cwd=ROOT):
    return subprocess.run(
        [str(cwd / "l2f"), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=120
    )


def test_help_lists_the_commands():
    out = _l2f("--help")
    assert out.returncode == 0
    for command in ("test", "demo", "eval", "plan"):
        assert command in out.stdout


def test_unknown_command_is_an_error_naming_it():
    out = _l2f("fly-to-the-moon")
    assert out.returncode != 0
    assert "unknown command 'fly-to-the-moon'" in out.stderr


def test_broken_environment_names_the_step(tmp_path):
    """A copy of the front end whose requirements cannot install fails at that step."""
    repo = tmp_path / "repo"
    (repo / "requirements").mkdir(parents=True)
    shutil.copy(ROOT / "l2f", repo / "l2f")
    shutil.copytree(ROOT / "tools", repo / "tools")
    for name in ("python.txt", "dev.txt", "ros-jazzy-pypi.txt"):
        (repo / "requirements" / name).write_text("")
    (repo / "requirements" / "constraints.txt").write_text("")
    (repo / "requirements" / "python.txt").write_text("l2f-no-such-package-anywhere==0.0.1\n")
    env = dict(os.environ, PIP_NO_INDEX="1", PIP_FIND_LINKS=str(tmp_path))
    out = _l2f("env", env=env, cwd=repo)
    assert out.returncode != 0
    assert "step 'install dependencies' failed" in out.stderr
    assert "l2f-no-such-package-anywhere" in out.stderr


def test_a_closed_stdout_pipe_does_not_stop_a_command():
    # ./l2f sim ... | head: the reader goes after a line. The pipe is closed here before
    # the command writes anything, so every print meets it closed.
    proc = subprocess.Popen(
        [str(ROOT / "l2f"), "scenarios", "--list"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    proc.stdout.close()
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == 0, err
    assert "BrokenPipeError" not in err


def test_env_run_again_in_its_own_output_keeps_each_path_once():
    # eval "$(./l2f env)" in a shell that ran it before: PATH and the prefix paths grew by
    # the venv and the workspace at every call.
    script = (
        'for i in 1 2 3; do eval "$(./l2f env)"; done; echo "$PATH"; echo "$AMENT_PREFIX_PATH"'
    )
    out = subprocess.run(
        ["bash", "-c", script],
        cwd=ROOT,
        env={"HOME": os.environ.get("HOME", "/root"), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    path, ament = out.stdout.strip().splitlines()[-2:]
    for value in (path, ament):
        entries = value.split(":")
        assert len(entries) == len(set(entries)), value
    assert str(ROOT / ".venv" / "bin") in path.split(":")
