"""The scores of one flown run: the per-run keys of fleet.json (``shared/spec/fleet-runs.md``).

Separation is the inf-norm distance of two UAS over continuous time: between two flown
samples both UAS are taken along the chord, whose exact minimum is
:func:`l2f_core.geometry.chord_minima` (the samples are 0.02 s apart, so the chord is
within ``u_max h^2 / 8 = 0.3 mm`` of the flown parabola). A *collision* is a pair closer
than :data:`CONTACT_M` (inf-norm) at some time: the propeller guards of two 92 mm
Crazyflies touch near there. Plans carry no STL mission here, so a UAS keeps its
mission when it stays inside its tube: ``|p - plan p|_inf <= rho`` at every sample.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from l2f_core.geometry import chord_minima
from l2f_deconflict.protocol.fleet_sim import PlanSpec
from l2f_sim.lockstep.harness import REACHED_M, FlownRun
from l2f_sim.lockstep.plans import goal, plan_state, plans_duration

CONTACT_M = 0.05
"""Two UAS closer than this (inf-norm) have collided [m]."""
DEADLOCK_S = 5.0
"""A UAS not at its goal that makes no progress for this long is deadlocked [s]."""
PROGRESS_M = 0.02
"""Progress: the distance to the goal shrinks below its best so far by this much [m]."""
TUBE_TOLERANCE_M = 1e-6
"""Round-off allowed on a tube's radius [m]."""


def pair_minima(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(minima over continuous time, minima at the samples), each (U, U) [m, inf-norm].

    Chord minima are evaluated only on intervals whose cheap lower bound
    ``(|z_0| + |z_1| - |z_1 - z_0|) / 2`` could beat the pair's sample minimum.
    """
    u = positions.shape[0]
    minima = np.full((u, u), np.inf)
    sample_minima = np.full((u, u), np.inf)
    for i in range(u - 1):
        z = positions[i][None] - positions[i + 1 :]  # (U-i-1, T, 3)
        gaps = np.max(np.abs(z), axis=-1)
        smin = gaps.min(axis=1)
        sample_minima[i, i + 1 :] = smin
        jump = np.max(np.abs(np.diff(z, axis=1)), axis=-1)
        bound = 0.5 * (gaps[:, :-1] + gaps[:, 1:] - jump)
        best = smin.copy()
        rows, cols = np.nonzero(bound < smin[:, None])
        if rows.size:
            vals, _ = chord_minima(z[rows, cols], z[rows, cols + 1])
            np.minimum.at(best, rows, vals)
        minima[i, i + 1 :] = best
    minima = np.minimum(minima, minima.T)
    sample_minima = np.minimum(sample_minima, sample_minima.T)
    return minima, sample_minima


def time_below(positions: np.ndarray, t: np.ndarray, delta: float) -> float:
    """Time [s] summed over pairs that a pair spends below ``delta`` (inf-norm).

    Per sample interval, the fraction of it below ``delta`` along the chord is exact for
    one axis and taken at the interval's ends otherwise (linear between them).
    """
    total = 0.0
    dt = np.diff(t)
    u = positions.shape[0]
    for i in range(u - 1):
        gaps = np.max(np.abs(positions[i][None] - positions[i + 1 :]), axis=-1)
        below = gaps < delta
        both = below[:, :-1] & below[:, 1:]
        one = below[:, :-1] ^ below[:, 1:]
        # Where one end is below: the crossing of delta, linear between the ends.
        g0, g1 = gaps[:, :-1], gaps[:, 1:]
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = np.where(g0 < delta, (delta - g0) / (g1 - g0), (delta - g1) / (g0 - g1))
        frac = np.clip(np.nan_to_num(frac), 0.0, 1.0)
        total += float(np.sum(both * dt) + np.sum(one * frac * dt))
    return total


def reach_times(run: FlownRun, plans: Mapping[int, PlanSpec]) -> np.ndarray:
    """Per UAS, the time from which it stays within REACHED_M of its goal (nan: never)."""
    out = np.full(len(run.uas_ids), np.nan)
    for j, uid in enumerate(run.uas_ids.tolist()):
        d = np.linalg.norm(run.positions[j] - goal(plans[uid]), axis=1)
        away = np.flatnonzero(d > REACHED_M)
        if not away.size:
            out[j] = run.t[0]
        elif away[-1] + 1 < len(run.t):
            out[j] = run.t[away[-1] + 1]
    return out


def deadlocked(run: FlownRun, plans: Mapping[int, PlanSpec]) -> np.ndarray:
    """(U,) bool: a UAS not at its goal made no progress for DEADLOCK_S after its plan began.

    Progress is a new best distance to the goal (by PROGRESS_M) or being at the goal; a
    UAS stopped short of its goal, or circling, is deadlocked after DEADLOCK_S.
    """
    out = np.zeros(len(run.uas_ids), dtype=bool)
    for j, uid in enumerate(run.uas_ids.tolist()):
        spec = plans[uid]
        d = np.linalg.norm(run.positions[j] - goal(spec), axis=1)
        best, since = np.inf, None
        for t, dist in zip(run.t, d, strict=True):
            if t < spec.t0 or dist <= REACHED_M or dist < best - PROGRESS_M:
                best, since = min(best, dist), t
                continue
            if since is not None and t - since >= DEADLOCK_S:
                out[j] = True
                break
    return out


def tubes_kept(run: FlownRun, plans: Mapping[int, PlanSpec]) -> np.ndarray:
    """(U,) bool: the UAS stayed inside its tube, ``|p - plan p|_inf <= rho``, at every sample."""
    out = np.zeros(len(run.uas_ids), dtype=bool)
    for j, uid in enumerate(run.uas_ids.tolist()):
        spec = plans[uid]
        planned = plan_state(spec, run.t)[0]
        excess = np.max(np.abs(run.positions[j] - planned)) - spec.rho
        out[j] = bool(excess <= TUBE_TOLERANCE_M)
    return out


def percentiles_ms(cpu_s: np.ndarray) -> dict:
    """{p50, p99, max} of the per-UAS-per-cycle process times, in ms."""
    ms = np.asarray(cpu_s, dtype=float).ravel() * 1e3
    if not ms.size:
        return {"p50": 0.0, "p99": 0.0, "max": 0.0}
    return {
        "p50": round(float(np.percentile(ms, 50)), 4),
        "p99": round(float(np.percentile(ms, 99)), 4),
        "max": round(float(ms.max()), 4),
    }


def run_metrics(run: FlownRun, plans: Mapping[int, PlanSpec], delta: float) -> dict:
    """The per-run keys of fleet.json (without ``seed`` and ``flown``).

    ``completion_s`` is the last reach time (null unless every UAS reached its goal) and
    ``plan_duration_s`` the last plan's end, both from the run's start.
    """
    u = len(run.uas_ids)
    minima, _ = pair_minima(run.positions)
    pair_min = minima[np.triu_indices(u, 1)]
    reached = reach_times(run, plans)
    duration = float(run.t[-1] - run.t[0])
    all_reached = bool(np.all(np.isfinite(reached)))
    return {
        "uas": u,
        "min_separation_m": round(float(pair_min.min()), 6) if pair_min.size else None,
        "time_below_delta_s": round(time_below(run.positions, run.t, delta), 4),
        "collisions": int(np.sum(pair_min < CONTACT_M)),
        "reached": int(np.sum(np.isfinite(reached))),
        "missions_kept": int(np.sum(tubes_kept(run, plans))),
        "completion_s": round(float(np.nanmax(reached)), 3) if all_reached else None,
        "plan_duration_s": round(plans_duration(plans), 3),
        "deadlock": bool(np.any(deadlocked(run, plans))),
        "cpu_ms_per_uas_cycle": percentiles_ms(run.cpu_s),
        "messages_per_uas_s": round(float(run.messages.sum() / (u * duration)), 3),
        "bytes_per_uas_s": round(float(run.bytes_sent.sum() / (u * duration)), 1),
        "flight_s": round(duration, 3),
        "lost_deliveries": int(run.lost),
    }


def summary(runs: list[dict], delta: float) -> dict:
    """``{runs, separated, all_reached, deadlocks}`` over the runs of one fleet.json."""
    return {
        "runs": len(runs),
        "separated": sum(
            1 for r in runs if r["min_separation_m"] is None or r["min_separation_m"] >= delta
        ),
        "all_reached": sum(1 for r in runs if r["reached"] == r["uas"]),
        "deadlocks": sum(1 for r in runs if r["deadlock"]),
    }
