"""3D figure of a mission's regions and its planned trajectories with robustness tubes.

Uses matplotlib's Agg back end (headless). A tube of radius ``rho`` (Definition 2) is the
union of cubes of side ``2 rho`` around the planned positions; it is drawn as the cubes'
outlines at every few steps, light enough that the trajectories stay readable.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from l2f_planner.fleet import FleetPlan  # noqa: E402
from l2f_planner.mission import Mission, RegionKind  # noqa: E402

_COLOURS = {
    RegionKind.GOAL: "tab:green",
    RegionKind.UNSAFE: "tab:red",
    RegionKind.REGION: "tab:blue",
}


def _box_faces(lo, hi) -> list[np.ndarray]:
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    c = np.array(
        [
            [x0, y0, z0],
            [x1, y0, z0],
            [x1, y1, z0],
            [x0, y1, z0],
            [x0, y0, z1],
            [x1, y0, z1],
            [x1, y1, z1],
            [x0, y1, z1],
        ]
    )
    idx = [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [0, 3, 7, 4]]
    return [c[i] for i in idx]


def plot_plan(mission: Mission, plan: FleetPlan, path, tube_every: int = 4) -> Path:
    """Save a 3D view of ``plan`` over ``mission``'s regions to ``path`` (PNG).

    Parameters
    ----------
    mission : Mission
    plan : FleetPlan
    path : path-like
        Output PNG.
    tube_every : int
        Draw a tube cube every this many steps (>= 1).
    """
    if tube_every < 1:
        raise ValueError(f"tube_every must be >= 1, got {tube_every!r}")
    fig = plt.figure(figsize=(8, 6))
    ax = fig.add_subplot(projection="3d")
    limits_lo, limits_hi = [], []
    for region in mission.regions:
        lo, hi = region.box.lo, region.box.hi
        if region.kind is RegionKind.WORKSPACE:
            limits_lo.append(lo)
            limits_hi.append(hi)
            continue
        colour = _COLOURS[region.kind]
        ax.add_collection3d(
            Poly3DCollection(
                _box_faces(lo, hi), facecolor=colour, alpha=0.2, edgecolor=colour, linewidth=0.5
            )
        )
        ax.text(*region.box.centre, region.name, fontsize=7)
    cmap = plt.get_cmap("tab10")
    for j, uid in enumerate(plan.uas_ids):
        p = plan.positions[j]
        colour = cmap(j % 10)
        ax.plot(
            p[:, 0],
            p[:, 1],
            p[:, 2],
            color=colour,
            lw=1.5,
            label=f"UAS {uid}: rho={plan.rho[j]:.3f} m",
        )
        ax.scatter(*p[0], color=colour, marker="*", s=60)
        r = plan.rho[j]
        if r > 0:
            for k in range(0, p.shape[0], tube_every):
                ax.add_collection3d(
                    Poly3DCollection(
                        _box_faces(p[k] - r, p[k] + r),
                        facecolor=colour,
                        alpha=0.04,
                        edgecolor=colour,
                        linewidth=0.1,
                    )
                )
    pts = plan.positions.reshape(-1, 3)
    lo = np.min([pts.min(axis=0)] + [np.asarray(b) for b in limits_lo], axis=0)
    hi = np.max([pts.max(axis=0)] + [np.asarray(b) for b in limits_hi], axis=0)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_xlabel("x east [m]")
    ax.set_ylabel("y north [m]")
    ax.set_zlabel("z up [m]")
    conflicts = ", ".join(f"{a}-{b}" for a, b in plan.conflicts) or "none"
    ax.set_title(f"{mission.name}: {plan.mode.value} plan, conflicts: {conflicts}", fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
