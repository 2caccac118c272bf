"""The Python examples of docs/examples/ that run without ROS processes run as documented."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_fleet_sweep_example_prints_a_result_per_method_and_size():
    script = ROOT / "docs" / "examples" / "fleet_sweep.py"
    done = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, env=os.environ, timeout=300
    )
    assert done.returncode == 0, done.stderr[-2000:]
    out = done.stdout.splitlines()
    results = [x for x in out if "FleetResult(" in x]
    heads = [x.split(",")[0] for x in results]
    assert heads == [f"{n} FleetResult({m}" for n in (4, 8) for m in ("pairwise", "orca")]
    assert sum("closest run: seed" in x for x in out) == 4
