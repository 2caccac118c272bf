"""What the visualisation node draws, as plain arrays (no ROS): tubes, regions, colours.

The node (:mod:`l2f_sim.nodes.viz_node`) turns these into ``nav_msgs/Path`` and
``visualization_msgs/MarkerArray`` messages for RViz or Foxglove, live or from a bag.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_PALETTE = np.array(
    [
        [0.12, 0.47, 0.71],
        [1.00, 0.50, 0.05],
        [0.17, 0.63, 0.17],
        [0.84, 0.15, 0.16],
        [0.58, 0.40, 0.74],
        [0.55, 0.34, 0.29],
        [0.89, 0.47, 0.76],
        [0.50, 0.50, 0.50],
    ]
)
REGION_COLOURS = {
    "goal": (0.2, 0.8, 0.2, 0.25),
    "unsafe": (0.9, 0.1, 0.1, 0.45),
    "workspace": (0.6, 0.6, 0.6, 0.05),
    "region": (0.2, 0.4, 0.9, 0.2),
}
"""RGBA of each region kind (``l2f_planner.mission.RegionKind`` values)."""


def uas_colour(uas_id: int, alpha: float = 1.0) -> tuple[float, float, float, float]:
    """A stable RGBA per UAS id."""
    r, g, b = _PALETTE[(int(uas_id) - 1) % len(_PALETTE)]
    return float(r), float(g), float(b), float(alpha)


def tube_centres(positions: np.ndarray, rho: float, max_cubes: int = 41) -> np.ndarray:
    """(K, 3) centres of the cubes of side ``2 rho`` that draw a plan's tube [m].

    The tube (inf-norm) is the union of these cubes at the plan's steps; longer plans are
    subsampled to at most ``max_cubes`` (none for a plan with ``rho <= 0``).
    """
    p = np.asarray(positions, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"positions must have shape (N, 3), got {p.shape}")
    if not np.isfinite(rho) or rho <= 0.0 or p.shape[0] == 0:
        return np.zeros((0, 3))
    idx = np.unique(np.linspace(0, p.shape[0] - 1, min(max_cubes, p.shape[0])).round())
    return p[idx.astype(int)]


@dataclass(frozen=True)
class RegionBox:
    """A mission region to draw: name, kind, centre and full size [m]."""

    name: str
    kind: str
    centre: tuple[float, float, float]
    size: tuple[float, float, float]


def mission_regions(mission) -> list[RegionBox]:
    """The boxes of an ``l2f_planner.mission.Mission`` (shared and per-UAS regions)."""
    out = []
    for r in mission.regions:
        lo, hi = np.asarray(r.box.lo, dtype=float), np.asarray(r.box.hi, dtype=float)
        out.append(
            RegionBox(
                r.name,
                r.kind.value,
                tuple(float(v) for v in (lo + hi) / 2),
                tuple(float(v) for v in hi - lo),
            )
        )
    return out


class FlownTrack:
    """A vehicle's flown positions, thinned to one point per ``spacing_m`` of travel."""

    def __init__(self, spacing_m: float = 0.02, max_points: int = 5000) -> None:
        if not np.isfinite(spacing_m) or spacing_m <= 0.0:
            raise ValueError(f"spacing_m must be > 0, got {spacing_m!r}")
        self.spacing_m = float(spacing_m)
        self.max_points = int(max_points)
        self.points: list[tuple[float, tuple[float, float, float]]] = []

    def add(self, t: float, p) -> bool:
        """Keep ``p`` (3,) at time ``t`` [s] if it is far enough from the last point kept."""
        q = tuple(float(v) for v in p)
        if not all(np.isfinite(q)):
            return False
        if self.points and np.max(np.abs(np.subtract(q, self.points[-1][1]))) < self.spacing_m:
            return False
        self.points.append((float(t), q))
        if len(self.points) > self.max_points:
            del self.points[0]
        return True
