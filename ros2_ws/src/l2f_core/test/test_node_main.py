"""The node processes' clean-up deadline: a stuck clean-up ends the process."""

import subprocess
import sys
import time

SCRIPT = """
import re, sys
from l2f_core.ros.node_main import exit_if_stuck
with exit_if_stuck({seconds}):
    if sys.argv[1] == "stuck":
        # Catastrophic backtracking: minutes in C code holding the GIL, as the
        # middleware does when it hangs in destroy_participant.
        re.match(r"(a+)+$", "a" * 34 + "b")
print("cleaned up")
"""


def _run(mode: str, seconds: float = 0.5):
    t = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT.format(seconds=seconds), mode],
        capture_output=True,
        text=True,
        timeout=60,
    )
    return proc, time.monotonic() - t


def test_a_stuck_clean_up_ends_the_process_with_a_traceback():
    proc, wall = _run("stuck")
    assert proc.returncode == 1, proc.stderr
    assert "Timeout" in proc.stderr and "cleaned up" not in proc.stdout
    assert wall < 20.0  # the backtracking alone takes minutes


def test_a_clean_up_that_finishes_is_left_alone():
    proc, _ = _run("quick", seconds=5.0)
    assert proc.returncode == 0, proc.stderr
    assert "cleaned up" in proc.stdout and proc.stderr == ""
