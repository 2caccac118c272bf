"""The figure of a run's analysis, from its bag alone (matplotlib, no ROS).

Left: 3D view of every UAS' mission plan (dashed), its robustness tube (cubes of side
2 rho at every fifth plan step, as the tube is an inf-norm ball around each step) and
the flown trajectory from the odometry (solid). Right: the flown pairwise separation
(inf-norm) over simulated time, with delta drawn.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from l2f_sim.bag import bag_typestore, read_bag

_CUBE_EDGES = [
    (a, b)
    for a, b in itertools.combinations(range(8), 2)
    if bin(a ^ b).count("1") == 1  # corners that differ in one coordinate
]


def bag_tracks(bag: Path | str, typestore=None):
    """({uas: (times [s], positions (K, 3) [m])} of the odometry, {uas: MissionPlan})."""
    store = typestore if typestore is not None else bag_typestore(bag)
    rows: dict[int, list] = {}
    plans: dict[int, object] = {}
    for m in read_bag(bag, store):
        parts = m.topic.split("/")
        if len(parts) != 3 or not parts[1].startswith("uas_"):
            continue
        uas = int(parts[1].removeprefix("uas_"))
        if parts[2] == "odom":
            s, p = m.msg.header.stamp, m.msg.pose.pose.position
            rows.setdefault(uas, []).append((s.sec + 1e-9 * s.nanosec, p.x, p.y, p.z))
        elif parts[2] == "plan":
            plans[uas] = m.msg
    tracks = {}
    for uas, r in sorted(rows.items()):
        arr = np.array(sorted(r))
        tracks[uas] = (arr[:, 0], arr[:, 1:])
    return tracks, plans


def _cube(ax, centre, half, color) -> None:
    corners = np.array([[(i >> k) & 1 for k in range(3)] for i in range(8)]) * 2 - 1
    pts = np.asarray(centre) + half * corners
    for a, b in _CUBE_EDGES:
        ax.plot(*pts[[a, b]].T, color=color, lw=0.3, alpha=0.35)


def plot_run(path: Path | str, bag: Path | str, delta: float, typestore=None) -> Path:
    """Write the figure of the module docstring to ``path`` (PNG); returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tracks, plans = bag_tracks(bag, typestore)
    fig = plt.figure(figsize=(12, 5))
    ax0 = fig.add_subplot(1, 2, 1, projection="3d")
    ax1 = fig.add_subplot(1, 2, 2)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, uas in enumerate(sorted(set(tracks) | set(plans))):
        c = colours[j % len(colours)]
        plan = plans.get(uas)
        if plan is not None and plan.positions:
            pp = np.array([[q.x, q.y, q.z] for q in plan.positions])
            ax0.plot(*pp.T, "--", color=c, lw=1, label=f"UAS {uas} plan (rho {plan.rho:.3f} m)")
            if plan.rho > 0:
                for centre in pp[::5]:
                    _cube(ax0, centre, float(plan.rho), c)
        if uas in tracks:
            ax0.plot(*tracks[uas][1].T, "-", color=c, lw=1.6)
    ax0.set(xlabel="x east [m]", ylabel="y north [m]", zlabel="z up [m]")
    ax0.set_title("plans (dashed) with tubes, flown (solid)")
    ax0.legend(fontsize=7, loc="upper left")
    for a, b in itertools.combinations(sorted(tracks), 2):
        (ta, pa), (tb, pb) = tracks[a], tracks[b]
        t, ia, ib = np.intersect1d(np.round(ta, 4), np.round(tb, 4), return_indices=True)
        ax1.plot(t, np.max(np.abs(pa[ia] - pb[ib]), axis=1), lw=1, label=f"{a}-{b}")
    ax1.axhline(delta, color="r", ls=":", label=f"delta {delta:g} m")
    ax1.set(
        xlabel="simulated time [s]",
        ylabel="inf-norm separation [m]",
        ylim=(0, 1.0),
        title="flown pairwise separation",
    )
    ax1.legend(fontsize=7)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
