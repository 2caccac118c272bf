"""Seeded generator of conflicting two-UAS look-aheads (the paper's test sets and harder ones).

The paper's setup (Sec. VI-A) in one sentence: "min-jerk trajectories, T = 4 s, dt = 0.1 s;
the initial and final waypoints were sampled uniformly at random from two 3D cubes close
to the fixed collision point, initial velocities were set to zero". Our reading, which
the ``paper`` family implements:

* there is one fixed collision point ``c`` (``collision_point``, default 1.5 m up);
* each UAS ``j`` flies one straight rest-to-rest min-jerk leg (zero velocity and
  acceleration at both ends, :func:`l2f_core.min_jerk.quintic_coefficients`) of
  duration ``T`` from an initial waypoint to a final waypoint;
* the "two 3D cubes" are, for each UAS, the cube of its initial waypoint and the cube of
  its final waypoint (side ``2 * cube_half_m``); their centres lie on a line through
  ``c`` with ``c`` at the midpoint (``collision_fraction = 0.5``), ``leg_m`` apart, so
  the nominal plans meet at ``c`` at ``t = T / 2``;
* UAS 1's leg has a uniformly random azimuth and UAS 2's leg a uniformly random azimuth
  relative to it (all encounter angles: crossing, head-on, overtaking);
* a sampled pair is kept only if it is a conflict (Definition 1 with ``delta``) both as
  planned and as flown by the model (``DoubleIntegrator.replay_plan``, as the scenario
  spec requires), if that conflict starts no earlier than ``min_first_conflict_s``
  (step 0 cannot be changed, so an earlier conflict is unresolvable by any method and
  would only blur the comparison), and if each plan, as flown, respects the model's
  bounds (a UAS that keeps its plan must be admissible).

Other families change one thing at a time: ``crossing`` (60-120 deg), ``head_on``
(170-190 deg), ``overtaking`` (same heading, UAS 1 about twice as fast), and HARD families
built for where greedy decisions fail. ``notes/measured-costs.md`` reports that greedy
separates ~99.8 % at rho/delta = 0.5 on the plain readings, far above the paper's 0.529;
on ``paper`` we measure 0.94-1.0 (``benchmarks/bench_l2f_table.py``). Greedy
picks, per step, the face of largest planned margin; where ``z = p1 - p2`` crosses zero
along its dominant axis with small offsets on the other two, greedy's face flips from one
side to the other (X+ -> X-) within a step or two, and at rho/delta = 0.5 the tubes leave
no run-up for the ~2 delta swing this needs (the plan's own motion covers it only when
the crossing is fast, above ~2 m/s). The MILP holds one face over the conflict instead.
So the HARD families combine small lateral offsets with moderate relative speeds
(0.3-1.5 m/s). On ``hard_inline`` greedy's separation rate over rho/delta = 0.5 / 0.95 /
1.15 has the shape of the paper's (0.529 / 0.836 / 0.994) while the MILP separates all;
the benchmark's JSON holds the measured figures.

* ``hard_inline``: overtaking in a shared lane, waypoints within 2 cm of the lane;
* ``hard_close``: the other reading of "cubes close to the collision point": 1 m legs
  with 5 cm cubes, any angle (slow, precise collisions);
* ``hard_parallel``: near-parallel legs of different lengths, long conflicts;
* ``hard_offcentre``: the collision at 15-30 % or 70-85 % of the legs (early or late in
  the horizon, where min-jerk speeds are low);
* ``hard_multileg``: two quintic segments per leg joined at a via point within 3 cm of
  the collision point (velocity at a via point = central difference of its neighbours,
  acceleration 0), i.e. the collision point taken literally as a waypoint of both UAS.

Generation is vectorised in batches of ``BATCH`` candidates drawn from
``numpy.random.default_rng(seed)``; the kept cases are the accepted candidates in draw
order, so a smaller ``count`` with the same seed yields a prefix of a larger one.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from l2f_core.min_jerk import evaluate_quintic, quintic_coefficients
from l2f_core.model import DoubleIntegrator
from l2f_deconflict.scenario_io import ScenarioSet

BATCH = 512
"""Candidates drawn per batch (fixed, so that results do not depend on ``count``)."""

GENERATOR_VERSION = 1
"""Recorded in every file; bump when a family's sampling changes."""


def _range(value, name: str, lo: float = -np.inf, hi: float = np.inf) -> tuple[float, float]:
    a, b = (float(v) for v in value)
    if not (np.isfinite(a) and np.isfinite(b)) or a > b or a < lo or b > hi:
        raise ValueError(
            f"{name} must be a finite range (lo <= hi) within [{lo}, {hi}], got {value!r}"
        )
    return (a, b)


@dataclass(frozen=True)
class FamilyConfig:
    """How one family of conflicts is sampled (all lengths [m], angles [deg], times [s]).

    Attributes
    ----------
    name : str
        Family name, written to the file as ``family``.
    description : str
        One line for humans.
    horizon_s, dt : float
        Look-ahead ``T`` and step; ``T / dt`` and ``T / (via_points + 1) / dt`` are integers.
    delta : float
        Minimum separation (inf-norm) [m].
    rho : float
        Tube radius written for both UAS [m] (the paper trained for 0.055).
    collision_point : (3,) tuple
        Fixed point the nominal legs pass through [m, ENU].
    leg1_m, leg2_m : (lo, hi)
        Distance between the centres of the initial and final cubes of UAS 1 / 2.
    heading1_deg : (lo, hi)
        Azimuth of UAS 1's leg, uniform.
    heading2_deg : (lo, hi)
        Azimuth of UAS 2's leg relative to UAS 1's, uniform; negated with probability 1/2
        when ``heading2_mirror``.
    elevation_deg : (lo, hi)
        Climb angle of each leg, uniform, drawn per UAS.
    cube_half_m : float
        Half side of the cubes the initial and final waypoints are drawn from.
    collision_fraction : (lo, hi)
        Fraction of the leg (between cube centres) at which it meets ``collision_point``,
        shared by both UAS so they arrive together; replaced by ``1 - f`` with probability
        1/2 when ``fraction_mirror``.
    via_points : int
        Intermediate waypoints per leg; via cube ``i`` is centred at fraction
        ``i / (via_points + 1)`` of the segment between the initial and final cube centres
        (so with one via point and ``collision_fraction = 0.5`` it is centred on the
        collision point).
    via_half_m : float
        Half side of the via cubes.
    min_first_conflict_s : float
        Earliest accepted conflict time.
    u_max, v_max : float
        Bounds each plan must respect as flown [m/s^2, m/s] (the model's defaults).
    """

    name: str
    description: str
    horizon_s: float = 4.0
    dt: float = 0.1
    delta: float = 0.1
    rho: float = 0.055
    collision_point: tuple[float, float, float] = (0.0, 0.0, 1.5)
    leg1_m: tuple[float, float] = (3.0, 3.0)
    leg2_m: tuple[float, float] = (3.0, 3.0)
    heading1_deg: tuple[float, float] = (0.0, 360.0)
    heading2_deg: tuple[float, float] = (0.0, 360.0)
    heading2_mirror: bool = False
    elevation_deg: tuple[float, float] = (0.0, 0.0)
    cube_half_m: float = 0.25
    collision_fraction: tuple[float, float] = (0.5, 0.5)
    fraction_mirror: bool = False
    via_points: int = 0
    via_half_m: float = 0.0
    min_first_conflict_s: float = 0.5
    u_max: float = 5.9
    v_max: float = 2.0

    def __post_init__(self) -> None:
        if not self.name or not self.name.replace("_", "").isalnum():
            raise ValueError(f"name must be a non-empty identifier, got {self.name!r}")
        for key in ("horizon_s", "dt", "delta", "u_max", "v_max"):
            v = float(getattr(self, key))
            if not np.isfinite(v) or v <= 0.0:
                raise ValueError(f"{key} must be finite and > 0, got {v!r}")
        for key in ("rho", "cube_half_m", "via_half_m", "min_first_conflict_s"):
            v = float(getattr(self, key))
            if not np.isfinite(v) or v < 0.0:
                raise ValueError(f"{key} must be finite and >= 0, got {v!r}")
        if int(self.via_points) != self.via_points or self.via_points < 0:
            raise ValueError(f"via_points must be an int >= 0, got {self.via_points!r}")
        n = self.horizon_s / self.dt
        n_seg = n / (self.via_points + 1)
        if abs(n - round(n)) > 1e-9 or abs(n_seg - round(n_seg)) > 1e-9 or round(n_seg) < 1:
            raise ValueError(
                f"horizon_s {self.horizon_s!r} must split into {self.via_points + 1} "
                f"segments of whole steps of dt {self.dt!r}"
            )
        cp = tuple(float(v) for v in self.collision_point)
        if len(cp) != 3 or not np.all(np.isfinite(cp)):
            raise ValueError(
                f"collision_point must be 3 finite numbers, got {self.collision_point!r}"
            )
        object.__setattr__(self, "collision_point", cp)
        for key, lo, hi in (
            ("leg1_m", 0.0, np.inf), ("leg2_m", 0.0, np.inf),
            ("heading1_deg", -720.0, 720.0), ("heading2_deg", -720.0, 720.0),
            ("elevation_deg", -90.0, 90.0), ("collision_fraction", 0.0, 1.0),
        ):  # fmt: skip
            object.__setattr__(self, key, _range(getattr(self, key), key, lo, hi))

    @property
    def n_steps(self) -> int:
        """Horizon N in steps."""
        return int(round(self.horizon_s / self.dt))

    def to_json(self) -> str:
        """The configuration as a JSON object (stored in the file as ``family_config``)."""
        return json.dumps(dataclasses.asdict(self), sort_keys=True)


_FAMILY_LIST = (
    FamilyConfig(
        name="paper",
        description="reading of the paper: straight min-jerk legs between cubes around a "
        "fixed collision point, met at T/2, any encounter angle",
    ),
    FamilyConfig(
        name="crossing",
        description="crossing at 60-120 deg, met at T/2",
        heading2_deg=(60.0, 120.0),
        heading2_mirror=True,
    ),
    FamilyConfig(
        name="head_on",
        description="head-on within 10 deg, met at T/2",
        heading2_deg=(170.0, 190.0),
    ),
    FamilyConfig(
        name="overtaking",
        description="same heading within 10 deg, UAS 1 about twice as fast as UAS 2",
        heading2_deg=(0.0, 10.0),
        heading2_mirror=True,
        leg1_m=(3.0, 3.5),
        leg2_m=(1.2, 1.8),
        cube_half_m=0.15,
    ),
    FamilyConfig(
        name="hard_inline",
        description="HARD: overtaking in a shared lane (same heading within 2 deg, waypoints "
        "within 2 cm of the lane), UAS 1 two to three times as fast",
        heading2_deg=(0.0, 2.0),
        heading2_mirror=True,
        leg1_m=(3.0, 3.5),
        leg2_m=(1.0, 2.0),
        cube_half_m=0.02,
    ),
    FamilyConfig(
        name="hard_close",
        description="HARD: cubes 0.5 m from the collision point (1 m legs, 5 cm cubes), any "
        "encounter angle: slow, precise collisions",
        leg1_m=(1.0, 1.0),
        leg2_m=(1.0, 1.0),
        cube_half_m=0.05,
    ),
    FamilyConfig(
        name="hard_parallel",
        description="HARD: near-parallel legs (within 4 deg) of different lengths, "
        "waypoints within 3 cm of the nominal legs",
        heading2_deg=(0.0, 4.0),
        heading2_mirror=True,
        leg1_m=(3.0, 3.0),
        leg2_m=(1.5, 4.5),
        cube_half_m=0.03,
    ),
    FamilyConfig(
        name="hard_offcentre",
        description="HARD: collision at 15-30 % or 70-85 % of 1.5 m legs, 5 cm cubes, any "
        "encounter angle",
        leg1_m=(1.5, 1.5),
        leg2_m=(1.5, 1.5),
        collision_fraction=(0.15, 0.3),
        fraction_mirror=True,
        cube_half_m=0.05,
    ),
    FamilyConfig(
        name="hard_multileg",
        description="HARD: two min-jerk segments per leg through a via point within 3 cm of "
        "the collision point, any encounter angle",
        via_points=1,
        via_half_m=0.03,
    ),
)

FAMILIES = MappingProxyType({f.name: f for f in _FAMILY_LIST})
"""Named families, read-only."""


def family_config(family: str | FamilyConfig) -> FamilyConfig:
    """The configuration of a named family (a config passes through)."""
    if isinstance(family, FamilyConfig):
        return family
    try:
        return FAMILIES[family]
    except KeyError:
        raise ValueError(f"family must be one of {sorted(FAMILIES)}, got {family!r}") from None


# --------------------------------------------------------------------------- sampling


def _directions(azimuth_deg: np.ndarray, elevation_deg: np.ndarray) -> np.ndarray:
    az, el = np.deg2rad(azimuth_deg), np.deg2rad(elevation_deg)
    return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)


def _piecewise_min_jerk(waypoints: np.ndarray, seg_steps: int, dt: float) -> np.ndarray:
    """States of a rest-to-rest chain of quintics through waypoints (B, W, 3) -> (B, N+1, 6).

    Interior velocities are central differences ``(w[i+1] - w[i-1]) / (2 T_seg)``, interior
    accelerations zero; each segment is the min-jerk quintic for its boundary states.
    """
    b, w, _ = waypoints.shape
    t_seg = seg_steps * dt
    vel = np.zeros_like(waypoints)
    if w > 2:
        vel[:, 1:-1] = (waypoints[:, 2:] - waypoints[:, :-2]) / (2.0 * t_seg)
    zero = np.zeros(b * 3)
    t_local = np.arange(seg_steps + 1) * dt
    pieces = []
    for s in range(w - 1):
        # Flatten (batch, axis) so one call handles every candidate and axis.
        coef = quintic_coefficients(
            waypoints[:, s].reshape(-1), vel[:, s].reshape(-1), zero,
            waypoints[:, s + 1].reshape(-1), vel[:, s + 1].reshape(-1), zero, t_seg,
        )  # fmt: skip
        p, v, _ = evaluate_quintic(coef, t_local)
        seg = np.concatenate([p.T.reshape(b, 3, -1), v.T.reshape(b, 3, -1)], axis=1)
        seg = np.transpose(seg, (0, 2, 1))
        pieces.append(seg if s == 0 else seg[:, 1:])
    return np.concatenate(pieces, axis=1)


def _sample_plans(cfg: FamilyConfig, rng: np.random.Generator, n: int):
    """Draw ``n`` candidate pairs.

    Returns
    -------
    x1, x2 : (n, N+1, 6) planned states of UAS 1 and 2 [m, m/s].
    centres : (n, 2, 2, 3) cube centres [uas, initial/final, axis] [m].
    frac : (n,) collision fraction of each pair.
    """
    c = np.asarray(cfg.collision_point)
    az1 = rng.uniform(*cfg.heading1_deg, size=n)
    rel = rng.uniform(*cfg.heading2_deg, size=n)
    if cfg.heading2_mirror:
        rel = np.where(rng.random(n) < 0.5, -rel, rel)
    e1 = _directions(az1, rng.uniform(*cfg.elevation_deg, size=n))
    e2 = _directions(az1 + rel, rng.uniform(*cfg.elevation_deg, size=n))
    frac = rng.uniform(*cfg.collision_fraction, size=n)
    if cfg.fraction_mirror:
        frac = np.where(rng.random(n) < 0.5, 1.0 - frac, frac)
    plans, centres = [], []
    for e, leg in ((e1, cfg.leg1_m), (e2, cfg.leg2_m)):
        length = rng.uniform(*leg, size=n)[:, None]
        c_start = c - frac[:, None] * length * e
        c_end = c + (1.0 - frac[:, None]) * length * e
        centres.append(np.stack([c_start, c_end], axis=1))
        start = c_start + rng.uniform(-cfg.cube_half_m, cfg.cube_half_m, size=(n, 3))
        end = c_end + rng.uniform(-cfg.cube_half_m, cfg.cube_half_m, size=(n, 3))
        # Via cubes are centred on the line between the cube centres (the nominal path).
        s = np.arange(1, cfg.via_points + 1) / (cfg.via_points + 1)
        via = c_start[:, None] + s[None, :, None] * (c_end - c_start)[:, None]
        via = via + rng.uniform(-cfg.via_half_m, cfg.via_half_m, size=via.shape)
        waypoints = np.concatenate([start[:, None], via, end[:, None]], axis=1)
        seg_steps = cfg.n_steps // (cfg.via_points + 1)
        plans.append(_piecewise_min_jerk(waypoints, seg_steps, cfg.dt))
    return plans[0], plans[1], np.stack(centres, axis=1), frac


def _first_conflict_step(p1: np.ndarray, p2: np.ndarray, delta: float) -> np.ndarray:
    """(B,) first step with ``|p1 - p2|_inf < delta``, or -1 when none."""
    conflict = np.max(np.abs(p1 - p2), axis=-1) < delta
    return np.where(conflict.any(axis=-1), np.argmax(conflict, axis=-1), -1)


def acceptance_mask(cfg: FamilyConfig, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """(B,) True where a candidate pair passes every acceptance rule of the module docstring.

    Parameters
    ----------
    cfg : FamilyConfig
    x1, x2 : (B, N+1, 6) planned states [m, m/s].
    """
    model = DoubleIntegrator(dt=cfg.dt, u_max=cfg.u_max, v_max=cfg.v_max)
    ok = np.ones(x1.shape[0], dtype=bool)
    k_min = int(np.ceil(cfg.min_first_conflict_s / cfg.dt - 1e-9))
    flown = []
    for x in (x1, x2):
        u = model.plan_inputs(x)
        xf = model.replay_plan(x)
        ok &= np.all(np.abs(u) <= cfg.u_max, axis=(-1, -2))
        ok &= np.all(np.abs(xf[..., 3:6]) <= cfg.v_max, axis=(-1, -2))
        ok &= np.all(np.abs(x[..., 3:6]) <= cfg.v_max, axis=(-1, -2))
        flown.append(xf)
    for p1, p2 in ((x1[..., 0:3], x2[..., 0:3]), (flown[0][..., 0:3], flown[1][..., 0:3])):
        first = _first_conflict_step(p1, p2, cfg.delta)
        ok &= first >= k_min
    return ok


def generate(
    family: str | FamilyConfig,
    count: int,
    seed: int,
    *,
    max_candidates: int | None = None,
) -> ScenarioSet:
    """Generate ``count`` conflicting pairs of one family, reproducibly from ``seed``.

    Parameters
    ----------
    family : str or FamilyConfig
        A name of :data:`FAMILIES` or a custom configuration.
    count : int
        Number of cases M >= 1.
    seed : int
        Seed of ``numpy.random.default_rng``; the same seed gives the same cases.
    max_candidates : int, optional
        Give up (``ValueError``) after drawing this many candidates; default
        ``max(200 * count, 20 * BATCH)``.

    Returns
    -------
    ScenarioSet
        ``x1``, ``x2`` (M, N+1, 6), both radii ``cfg.rho``; extras ``family`` (str),
        ``seed`` (int64), ``family_config`` (JSON str), ``generator_version`` (int64),
        ``candidate_index`` (M,) int64 (draw order of each kept pair),
        ``acceptance_rate`` (float64, kept / drawn), ``cube_centres`` (M, 2, 2, 3)
        float64 (centres of the [UAS 1/2][initial/final] waypoint cubes [m]) and
        ``collision_fraction`` (M,) float64.
    """
    cfg = family_config(family)
    if int(count) != count or count < 1:
        raise ValueError(f"count must be an int >= 1, got {count!r}")
    if int(seed) != seed or seed < 0:
        raise ValueError(f"seed must be an int >= 0, got {seed!r}")
    count, seed = int(count), int(seed)
    limit = max(200 * count, 20 * BATCH) if max_candidates is None else int(max_candidates)
    rng = np.random.default_rng(seed)
    kept1, kept2, kept_idx, kept_c, kept_f = [], [], [], [], []
    drawn = n_kept = 0
    while n_kept < count:
        if drawn >= limit:
            raise ValueError(
                f"family {cfg.name!r} accepted only {n_kept} of {drawn} candidates "
                f"(max_candidates={limit}); loosen its configuration"
            )
        x1, x2, centres, frac = _sample_plans(cfg, rng, BATCH)
        ok = np.flatnonzero(acceptance_mask(cfg, x1, x2))[: count - n_kept]
        kept1.append(x1[ok])
        kept2.append(x2[ok])
        kept_c.append(centres[ok])
        kept_f.append(frac[ok])
        kept_idx.append(drawn + ok)
        n_kept += ok.size
        drawn += BATCH
    x1 = np.concatenate(kept1)
    x2 = np.concatenate(kept2)
    idx = np.concatenate(kept_idx).astype(np.int64)
    # Acceptance over the candidates actually needed (up to the last kept one).
    rate = count / float(idx[-1] + 1)
    rho = np.full(count, cfg.rho)
    extras = {
        "family": np.array(cfg.name),
        "seed": np.int64(seed),
        "family_config": np.array(cfg.to_json()),
        "generator_version": np.int64(GENERATOR_VERSION),
        "candidate_index": idx,
        "acceptance_rate": np.float64(rate),
        "cube_centres": np.concatenate(kept_c),
        "collision_fraction": np.concatenate(kept_f),
    }
    return ScenarioSet(cfg.dt, cfg.delta, x1, x2, rho, rho.copy(), extras)
