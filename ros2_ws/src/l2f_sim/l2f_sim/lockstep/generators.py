"""Seeded scenario generators of the lockstep fleet harness: plans of 2 to 256 UAS.

Every generator returns ``{uas_id: PlanSpec}`` (:class:`l2f_deconflict.protocol.fleet_sim.
PlanSpec`: ``t0`` [s], ``dt`` [s], ``(K, 6)`` states ``[p, v]`` of rest-to-rest min-jerk
legs, tube radius ``rho`` [m], priority). A leg's duration is the shortest that keeps its
peak speed within :data:`SPEED_LIMIT` and its peak acceleration within
:data:`ACCEL_LIMIT` (Euclidean, so each axis keeps the paper's ``|v_i| <= 2 m/s`` and
``|u_i| <= 5.9 m/s^2`` with room for the avoidance manoeuvres). Generators are named on
the command line with their parameters, ``circle_swap:n=32,radius=3``
(:func:`parse_generator`); an unknown name or parameter, or a value out of range, is a
``ValueError`` naming it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from l2f_core.min_jerk import rest_to_rest
from l2f_deconflict.protocol.fleet_sim import PlanSpec

SPEED_LIMIT = 1.5
"""Peak planned speed [m/s] (the paper's per-axis limit is 2 m/s)."""
ACCEL_LIMIT = 3.0
"""Peak planned acceleration [m/s^2] (the paper's per-axis limit is 5.9 m/s^2)."""
MIN_JERK_PEAK_SPEED = 1.875
"""Peak speed of a rest-to-rest min-jerk leg over distance d in time T: 1.875 d / T."""
MIN_JERK_PEAK_ACCEL = 5.7735
"""Peak acceleration of that leg: 5.7735 d / T^2 (10 / sqrt(3))."""
START_S = 1.0
"""Plans start this long after the run [s] (the protocol's first look-aheads go out first)."""
PLAN_DT = 0.1
"""Sampling time of generated plans [s] (the protocol's grid)."""


def leg_duration(distance: float) -> float:
    """Shortest min-jerk leg duration [s] within the speed and acceleration limits."""
    d = max(float(distance), 1e-6)
    t = max(MIN_JERK_PEAK_SPEED * d / SPEED_LIMIT, np.sqrt(MIN_JERK_PEAK_ACCEL * d / ACCEL_LIMIT))
    return float(np.ceil(t / PLAN_DT) * PLAN_DT)


def legs_to_plans(
    starts: np.ndarray, goals: np.ndarray, t0: np.ndarray, rho: float
) -> dict[int, PlanSpec]:
    """Rest-to-rest plans from ``starts`` to ``goals`` (n, 3) [m] at times ``t0`` (n,) [s].

    Every leg of a fleet has the duration of its longest leg, so that converging traffic
    meets where it was generated to meet. UAS ``i + 1`` has priority ``i + 1``.
    """
    duration = leg_duration(float(np.max(np.linalg.norm(goals - starts, axis=1))))
    plans = {}
    for i, (s, g) in enumerate(zip(starts, goals, strict=True)):
        p, v = rest_to_rest(s, g, duration, PLAN_DT)
        plans[i + 1] = PlanSpec(float(t0[i]), PLAN_DT, np.hstack([p, v]), float(rho), i + 1)
    return plans


def _start_times(rng: np.random.Generator, n: int, jitter_s: float) -> np.ndarray:
    return START_S + rng.uniform(0.0, jitter_s, n) if jitter_s > 0 else np.full(n, START_S)


def circle_radius(n: int) -> float:
    """Radius [m] of a circle of ``n`` UAS 0.5 m apart along it, at least 3 m."""
    return max(3.0, 0.5 * n / (2 * np.pi))


def circle_swap(n, radius, jitter, rho, altitude, seed) -> dict[int, PlanSpec]:
    """N UAS evenly on a horizontal circle fly to the opposite point, all through the centre.

    ``radius`` 0 [m]: :func:`circle_radius` (neighbours 0.5 m apart on the circle).
    ``jitter`` [m] perturbs every start and goal (uniform per axis, ``+-jitter``; angles
    by ``jitter / radius``) and the start times (``+-jitter`` / speed); 0: exact symmetry.
    """
    if 0 < radius < 0.5:
        raise ValueError(f"radius: must be 0 (automatic) or >= 0.5, got {radius}")
    rng = np.random.default_rng(seed)
    radius = radius or circle_radius(n)
    a = 2 * np.pi * np.arange(n) / n + rng.uniform(-1, 1, n) * jitter / radius
    starts = np.stack([radius * np.cos(a), radius * np.sin(a), np.full(n, altitude)], axis=1)
    goals = -starts * np.array([1, 1, 0]) + np.array([0, 0, altitude])
    goals = goals + rng.uniform(-jitter, jitter, (n, 3)) * np.array([1, 1, 0.5])
    return legs_to_plans(starts, goals, _start_times(rng, n, jitter / SPEED_LIMIT), rho)


def symmetric_circle(n, radius, rho, altitude, seed) -> dict[int, PlanSpec]:
    """:func:`circle_swap` without jitter: exactly symmetric, every UAS starts at once."""
    return circle_swap(n, radius, 0.0, rho, altitude, seed)


def sphere_swap(n, radius, jitter, rho, altitude, seed) -> dict[int, PlanSpec]:
    """N UAS on a sphere (Fibonacci points) fly to the antipodal point, through the centre."""
    rng = np.random.default_rng(seed)
    k = np.arange(n) + 0.5
    polar = np.arccos(1 - 2 * k / n)
    azimuth = np.pi * (1 + 5**0.5) * k
    unit = np.stack(
        [np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth), np.cos(polar)], axis=1
    )
    centre = np.array([0.0, 0.0, altitude + radius])
    starts = centre + radius * unit + rng.uniform(-jitter, jitter, (n, 3))
    goals = centre - radius * unit + rng.uniform(-jitter, jitter, (n, 3))
    return legs_to_plans(starts, goals, _start_times(rng, n, jitter / SPEED_LIMIT), rho)


def _spread_points(rng, n: int, low: np.ndarray, high: np.ndarray, spacing: float, what: str):
    """``n`` uniform points in the box [low, high] at least ``spacing`` apart (inf-norm)."""
    points: list[np.ndarray] = []
    for _ in range(200 * n):
        p = rng.uniform(low, high)
        if all(np.max(np.abs(p - q)) >= spacing for q in points):
            points.append(p)
            if len(points) == n:
                return np.array(points)
    raise ValueError(
        f"density: {n} {what} do not fit {spacing} m apart in a box of {high - low} m; "
        "lower the density"
    )


def crossings(n, density, per, height, rho, seed) -> dict[int, PlanSpec]:
    """Random crossings: N UAS from random starts to random goals in a box at a density.

    ``density`` is UAS per m^3 of the box (``per=m3``: a cube) or per m^2 of its
    footprint (``per=m2``: a square footprint ``height`` m tall). Starts and goals are
    0.3 m apart (inf-norm); a goal lies at least half the box's side from its start.
    """
    rng = np.random.default_rng(seed)
    if per == "m3":
        side = (n / density) ** (1 / 3)
        size = np.full(3, side)
    else:
        side = (n / density) ** 0.5
        size = np.array([side, side, height])
    low = np.array([-side / 2, -side / 2, 0.5])
    starts = _spread_points(rng, n, low, low + size, 0.3, "starts")
    goals = np.empty_like(starts)
    for i in range(n):
        for _ in range(1000):
            g = rng.uniform(low, low + size)
            apart = all(np.max(np.abs(g - q)) >= 0.3 for q in goals[:i])
            if np.linalg.norm(g - starts[i]) >= side / 2 and apart:
                goals[i] = g
                break
        else:
            raise ValueError(f"density: no goal found for UAS {i + 1}; lower the density")
    return legs_to_plans(starts, goals, _start_times(rng, n, 0.5), rho)


def corridors(n, length, width, gap, rho, seed) -> dict[int, PlanSpec]:
    """Two opposing streams in one corridor along x: half fly east, half west, head-on.

    Each stream keeps ``gap`` [m] between its UAS along the corridor; lateral and
    vertical offsets are uniform within ``width`` [m]. The corridor is lengthened to
    ``2 gap`` per UAS of a stream where ``length`` is shorter, so that the streams pass
    each other completely and no goal lies on the other stream's.
    """
    rng = np.random.default_rng(seed)
    east = (n + 1) // 2
    length = max(length, 2 * east * gap)
    j = np.r_[np.arange(east), np.arange(n - east)]
    sign = np.r_[np.ones(east), -np.ones(n - east)]
    x0 = -sign * (length / 2 + j * gap)
    offsets = rng.uniform(-width / 2, width / 2, (n, 2))
    starts = np.stack([x0, offsets[:, 0], 1.5 + offsets[:, 1]], axis=1)
    goals = starts + np.stack([sign * length, np.zeros(n), np.zeros(n)], axis=1)
    return legs_to_plans(starts, goals, _start_times(rng, n, 0.2), rho)


def vertiport_merge(n, radius, spacing, rho, seed) -> dict[int, PlanSpec]:
    """N UAS on a half circle merge into one approach line (goals ``spacing`` m apart on it).

    Goals are assigned in a random order, so the paths into the approach cross.
    """
    rng = np.random.default_rng(seed)
    a = np.pi * (np.arange(n) + 0.5) / n + rng.uniform(-0.2, 0.2, n) / n
    starts = np.stack(
        [radius * np.cos(a), radius * np.sin(a), 1.0 + rng.uniform(0, 1.0, n)], axis=1
    )
    slots = rng.permutation(n)
    goals = np.stack([np.zeros(n), -0.5 - spacing * slots, np.full(n, 1.5)], axis=1)
    return legs_to_plans(starts, goals, _start_times(rng, n, 0.3), rho)


@dataclass(frozen=True)
class Param:
    """One generator parameter: default, bounds (inclusive unless ``open``), choices."""

    default: object
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    integer: bool = False
    choices: tuple[str, ...] = ()

    def parse(self, name: str, text: str):
        """The value of ``text`` (``ValueError`` naming ``name``)."""
        if self.choices:
            if text not in self.choices:
                raise ValueError(f"{name}: must be one of {', '.join(self.choices)}, got {text!r}")
            return text
        try:
            value = int(text) if self.integer else float(text)
        except ValueError:
            kind = "an integer" if self.integer else "a number"
            raise ValueError(f"{name}: must be {kind}, got {text!r}") from None
        self.check(name, value)
        return value

    def check(self, name: str, value) -> None:
        """``ValueError`` naming ``name`` when ``value`` is out of range."""
        if not np.isfinite(value):
            raise ValueError(f"{name}: must be finite, got {value}")
        if self.low is not None and (value < self.low or (self.low_open and value == self.low)):
            op = ">" if self.low_open else ">="
            raise ValueError(f"{name}: must be {op} {self.low}, got {value}")
        if self.high is not None and value > self.high:
            raise ValueError(f"{name}: must be <= {self.high}, got {value}")


_N = Param(16, 2, 256, integer=True)
_RHO = Param(0.25, 0.0, 5.0, low_open=True)
_RADIUS = Param(0.0, 0.0, 50.0)  # 0: circle_radius(n)
GENERATORS: dict[str, tuple[Callable, dict[str, Param]]] = {
    "circle_swap": (
        circle_swap,
        {"n": _N, "radius": _RADIUS, "jitter": Param(0.05, 0.0, 1.0),
         "rho": _RHO, "altitude": Param(1.5, 0.2, 100.0)},
    ),
    "symmetric_circle": (
        symmetric_circle,
        {"n": _N, "radius": _RADIUS, "rho": _RHO, "altitude": Param(1.5, 0.2, 100.0)},
    ),
    "sphere_swap": (
        sphere_swap,
        {"n": _N, "radius": Param(3.0, 0.5, 50.0), "jitter": Param(0.05, 0.0, 1.0),
         "rho": _RHO, "altitude": Param(0.5, 0.2, 100.0)},
    ),
    "crossings": (
        crossings,
        {"n": _N, "density": Param(0.3, 0.0, 20.0, low_open=True),
         "per": Param("m3", choices=("m3", "m2")), "height": Param(1.0, 0.1, 50.0),
         "rho": _RHO},
    ),
    "corridors": (
        corridors,
        {"n": _N, "length": Param(6.0, 1.0, 100.0), "width": Param(0.3, 0.0, 5.0),
         "gap": Param(0.6, 0.3, 10.0), "rho": _RHO},
    ),
    "vertiport_merge": (
        vertiport_merge,
        {"n": _N, "radius": Param(4.0, 1.0, 50.0), "spacing": Param(0.4, 0.3, 5.0),
         "rho": _RHO},
    ),
}  # fmt: skip
"""Generator name -> (function, its parameters); every function also takes ``seed``."""


@dataclass(frozen=True)
class GeneratorSpec:
    """A generator with its parameters (``circle_swap:n=32,radius=3``)."""

    name: str
    params: tuple[tuple[str, object], ...]

    def plans(self, seed: int) -> dict[int, PlanSpec]:
        """The plans of this generator for ``seed``."""
        function = GENERATORS[self.name][0]
        return function(**dict(self.params), seed=int(seed))

    @property
    def text(self) -> str:
        """The spec in full, every parameter named (``circle_swap:n=32,radius=3.0,...``)."""
        return f"{self.name}:" + ",".join(f"{k}={v}" for k, v in self.params)


def parse_generator(text: str) -> GeneratorSpec:
    """``NAME[:key=value,...]`` -> :class:`GeneratorSpec` (defaults for the keys left out).

    Raises ``ValueError`` naming the generator, the parameter and the value at fault.
    """
    name, _, rest = str(text).partition(":")
    if name not in GENERATORS:
        raise ValueError(
            f"scenario: {name!r} is neither a plan file (.npz) nor a generator "
            f"(known: {', '.join(sorted(GENERATORS))})"
        )
    table = GENERATORS[name][1]
    values = {k: p.default for k, p in table.items()}
    for item in filter(None, rest.split(",")):
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq:
            raise ValueError(f"{name}: parameter {item!r} must be key=value")
        if key not in table:
            raise ValueError(f"{name}.{key}: unknown parameter (known: {', '.join(table)})")
        values[key] = table[key].parse(f"{name}.{key}", value.strip())
    return GeneratorSpec(name, tuple(values.items()))
