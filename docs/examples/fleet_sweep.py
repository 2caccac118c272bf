"""A sweep in Python: the lockstep fleet of ./l2f fleet at growing N, two methods side by side.

Run with ``eval "$(./l2f env)" && python docs/examples/fleet_sweep.py`` (about 20 s).
"""

import tempfile

from l2f_sim.lockstep.api import fly_fleet

out = tempfile.mkdtemp(prefix="fleet_sweep_")
for n in (4, 8):
    results = fly_fleet(
        f"circle_swap:n={n}", methods=("pairwise", "orca"), seeds=2, out=f"{out}/n{n}"
    )
    for result in results.values():
        print(n, result)  # FleetResult(pairwise, circle_swap:n=4: 2/2 keep 0.1 m, ...)
        worst = min(result.runs, key=lambda r: r.min_separation_m)
        print(
            f"  closest run: seed {worst.seed}, {worst.min_separation_m:.3f} m, "
            f"CPU p99 {worst.cpu_ms_per_uas_cycle.p99:.1f} ms per UAS per cycle"
        )
