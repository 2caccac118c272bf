"""Programmatic missions: a scalable circle swap and perturbed initial conditions.

``circle_swap_mission(n)`` places ``n`` UAS evenly on a horizontal circle around a central
pillar (a no-fly zone); each must reach, within ``duration``, a goal box at the antipodal
point of the circle while avoiding the pillar and staying in the arena. Every path crosses
every other one near the pillar, so independent plans conflict as in the paper's case
study, and the number of UAS scales freely (2, 4, 8, 16 in the benchmark).
"""

from __future__ import annotations

import math

import numpy as np

from l2f_planner.mission import Mission, parse_mission


def circle_swap_document(
    n_uas: int,
    radius: float = 1.5,
    altitude: float = 1.0,
    goal_half_width: float = 0.2,
    pillar_half_width: float = 0.3,
    duration: float = 4.0,
    dt: float = 0.1,
    delta: float = 0.1,
) -> dict:
    """The mission document (as a mission YAML would parse) of a circle swap.

    Parameters
    ----------
    n_uas : int
        Number of UAS, >= 1.
    radius : float
        Circle radius [m].
    altitude : float
        Flight altitude of starts and goal centres [m].
    goal_half_width : float
        Half side of each goal cube [m] (the best achievable robustness).
    pillar_half_width : float
        Half side of the central pillar (full arena height) [m].
    duration, dt, delta : float
        As in a mission file [s, s, m].
    """
    if not isinstance(n_uas, int) or n_uas < 1:
        raise ValueError(f"n_uas must be an int >= 1, got {n_uas!r}")
    if not (radius > goal_half_width + pillar_half_width):
        raise ValueError(f"radius {radius!r} must clear the pillar and the goals")
    span = radius + 1.0
    regions = {
        "arena": {
            "lo": [-span, -span, 0.0],
            "hi": [span, span, altitude + 1.5],
            "kind": "workspace",
        },
        "pillar": {
            "lo": [-pillar_half_width, -pillar_half_width, 0.0],
            "hi": [pillar_half_width, pillar_half_width, altitude + 1.5],
            "kind": "unsafe",
        },
    }
    uas = []
    for j in range(n_uas):
        theta = 2.0 * math.pi * j / n_uas
        start = [radius * math.cos(theta), radius * math.sin(theta), altitude]
        goal = [-start[0], -start[1], altitude]
        name = f"goal_{j + 1}"
        regions[name] = {
            "lo": [c - goal_half_width for c in goal],
            "hi": [c + goal_half_width for c in goal],
            "kind": "goal",
        }
        uas.append(
            {
                "id": j + 1,
                "initial": {"position": start},
                "mission": {"eventually": {"interval": [0.0, duration], "formula": {"in": name}}},
            }
        )
    return {
        "name": f"circle_swap_{n_uas}uas",
        "dt": dt,
        "duration": duration,
        "delta": delta,
        "regions": regions,
        "obstacles": ["pillar"],
        "workspace": "arena",
        "uas": uas,
    }


def circle_swap_mission(n_uas: int, **kwargs) -> Mission:
    """Parsed :func:`circle_swap_document` (same arguments)."""
    return parse_mission(circle_swap_document(n_uas, **kwargs))


def perturbed_initial_positions(
    mission: Mission, count: int, spread: float, seed: int
) -> np.ndarray:
    """``count`` sets of initial positions, (count, U, 3) [m], uniform within ``+-spread``.

    Parameters
    ----------
    mission : Mission
        Its initial positions are the centres.
    count : int
        Number of sets, >= 1.
    spread : float
        Half width of the uniform perturbation on every axis [m], >= 0.
    seed : int
    """
    if not isinstance(count, int) or count < 1:
        raise ValueError(f"count must be an int >= 1, got {count!r}")
    if not (math.isfinite(spread) and spread >= 0.0):
        raise ValueError(f"spread must be finite and >= 0, got {spread!r}")
    rng = np.random.default_rng(seed)
    base = mission.initial_states()[:, 0]
    return base[None] + rng.uniform(-spread, spread, size=(count,) + base.shape)
