"""Fly a fleet from Python: the head-on scenario, both UAS in one process, and its bag read back.

Run from the repository root in the project's environment:

    eval "$(./l2f env)" && python docs/examples/fly_fleet.py

``l2f_sim.sim_cli.main`` is ``./l2f sim`` without the shell (it returns the exit status);
``l2f_sim.analysis.analyze_bag`` is ``./l2f bag analyze``.
"""

import json
import tempfile
from pathlib import Path

from l2f_sim.analysis import analyze_bag
from l2f_sim.sim_cli import main as l2f_sim

runs = Path("runs")
runs.mkdir(exist_ok=True)
out = Path(tempfile.mkdtemp(prefix="headon_", dir=runs))  # --out must be new or empty
status = l2f_sim(
    ["headon_2uas", "--compose", "--uas-per-host", "2", "--no-viz", "--out", str(out)]
)
report = json.loads((out / "report.json").read_text())
print("exit status", status, "outcome", report["outcome"], "nodes", report["nodes"])

metrics = analyze_bag(out / "bag", mission=out / "mission.yaml")
print(f"flown minimum separation {metrics.min_separation_m:.3f} m (delta {metrics.delta} m)")
for vehicle in metrics.vehicles:
    print(
        f"UAS {vehicle.uas_id}: robustness planned {vehicle.rho_plan:.3f} m, "
        f"flown {vehicle.rho_flown:.3f} m"
    )
