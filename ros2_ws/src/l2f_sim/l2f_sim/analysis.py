"""Metrics of a flown run, from its rosbag2 directory alone.

From the odometry (``/uas_<id>/odom``, header stamps in simulated time) the flown minimum
pairwise separation (inf-norm, the paper's distance) per pair and overall, between the
samples too (consecutive samples joined by chords,
:func:`l2f_core.geometry.chord_minima`) and at the samples alone, and how many
samples fell below ``delta``; from ``/l2f/events`` the collisions and the count of every
event code; from the latched plans (``/uas_<id>/plan``) each UAS' planned robustness and,
with the mission (its STL formulas), the robustness of the flown trajectory sampled at the
plan's steps and the largest deviation from the plan (Corollary 1: a flown trajectory that
stays within ``rho`` of its plan at every step satisfies the mission); counts of
look-aheads per UAS and of messages per topic; from the setpoints (``/uas_<id>/setpoint``,
simulated-time stamps) the share of 10 Hz cycles that sent none, the largest commanded
acceleration and the largest distance between a setpoint and the flown position at its
stamp (how well the vehicle could follow what the CA-MPC asked); from the intended
look-aheads (``/uas_<id>/intended``, the newest sent by each odometry sample's stamp,
evaluated exactly as :class:`l2f_sim.trajectory.ZohTrajectory`) the tracking error at
every odometry sample, per UAS and over the fleet (p50 / p99 / max); from the
``resolution_latency`` events (wall clock, measured by the CA-MPC nodes: from the
reception of the look-ahead, or the cycle, that revealed a conflict to the lower-priority
UAS' adoption of the revision) their p50 / p99, also without the time the look-ahead
waited in its host behind the other hosted UAS, and likewise of the
``conflict_duration`` events (from the first of a run of exchanges with one peer,
rejected ones retried, to the adoption).

Everything is computed from message contents and simulated-time stamps, never from the
recorder's receive times, so a bag replayed over DDS and recorded again gives the same
metrics (``timing`` holds the only wall-clock figures).
"""

from __future__ import annotations

import itertools
import json
import re
from collections import Counter, defaultdict
from dataclasses import asdict, dataclass, field

import numpy as np

from l2f_core.geometry import chord_minima
from l2f_sim.bag import bag_typestore, read_bag
from l2f_sim.trajectory import ZohTrajectory

_ODOM = re.compile(r"^/uas_(\d+)/odom$")
_PLAN = re.compile(r"^/uas_(\d+)/plan$")
_SETPOINT = re.compile(r"^/uas_(\d+)/setpoint$")
_INTENDED = re.compile(r"^/uas_(\d+)/intended$")
CYCLE_S = 0.1
"""Period of the onboard cycle [s] (10 Hz)."""


def _stamp_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


@dataclass(frozen=True)
class PairSeparation:
    """Flown separation of one pair, over the odometry samples both have."""

    uas_a: int
    uas_b: int
    min_separation_m: float
    """Smallest inf-norm distance of the centres [m], between the samples too: each pair of
    consecutive common samples is joined by a straight chord (between 40 Hz samples a pair
    whose accelerations differ by 11.8 m/s^2, both at the CA-MPC's bound, leaves its chord
    by at most 0.9 mm)."""
    time_s: float
    """When it happened [s, simulated]."""
    samples: int
    samples_below_delta: int
    min_sampled_separation_m: float
    """Smallest inf-norm distance at the samples only [m] (>= ``min_separation_m``; closing
    at 2.8 m/s, two 40 Hz samples can straddle a contact 7 cm apart)."""
    max_sample_gap_s: float
    """Longest interval between two consecutive common samples [s] (lost odometry makes
    the chords longer)."""


@dataclass(frozen=True)
class VehicleMetrics:
    """One vehicle's flight against its plan."""

    uas_id: int
    odom_samples: int
    first_s: float
    last_s: float
    rho_plan: float | None
    """Robustness of the plan as published (tube radius) [m]."""
    rho_flown: float | None
    """Robustness of the flown trajectory at the plan's steps [m] (None: no mission or the
    odometry does not cover the plan)."""
    max_deviation_m: float | None
    """Largest inf-norm distance flown - plan at the plan's steps [m]."""
    within_tube: bool | None
    """``max_deviation_m <= rho_plan``."""
    min_altitude_m: float
    """Lowest flown altitude [m] (about 0.013 m: on the ground, e.g. after a crash)."""
    max_setpoint_accel: float | None = None
    """Largest feed-forward acceleration of the setpoints, inf-norm [m/s^2] (None: no
    setpoints); the CA-MPC's input bound is 5.9 per axis."""
    max_tracking_error_m: float | None = None
    """Largest inf-norm distance setpoint position - flown position at the setpoint's
    stamp [m] (None: no setpoint within the odometry)."""
    intended_tracking_m: dict = field(default_factory=dict)
    """``count``, ``p50``, ``p99``, ``max`` of the inf-norm distance flown - intended
    position at each odometry sample that a sent look-ahead covers [m] (empty: none)."""


@dataclass(frozen=True)
class BagMetrics:
    """Everything :func:`analyze_bag` measures (see the module docstring)."""

    delta: float
    vehicles: tuple[VehicleMetrics, ...]
    pairs: tuple[PairSeparation, ...]
    min_separation_m: float | None
    separation_below_delta: bool | None
    collisions: tuple[dict, ...]
    event_counts: dict
    lookahead_counts: dict
    topic_counts: dict
    sim_time_s: float | None
    run_info: dict
    timing: dict
    missed_cycles: dict
    """Per UAS: ``cycles`` expected between its first and last setpoint, ``missed`` (gaps
    of more than 1.5 periods count ``round(gap / period) - 1``) and ``share``."""
    resolution_latency_s: dict
    """``count``, ``p50``, ``p99``, ``max`` of the recorded ``resolution_latency`` events
    [s, wall clock]; empty without any."""
    resolution_latency_after_hold_s: dict
    """The same less the time each look-ahead was held in its host before the UAS'
    check (behind the other hosted UAS' work; :data:`HELD_IN_HOST` in the event's
    detail): the figure of a UAS with a computer of its own [s, wall clock]."""
    conflict_duration_s: dict
    """The same of the ``conflict_duration`` events (a conflict's exchanges, retries
    included) [s, wall clock]."""
    intended_tracking_m: dict = field(default_factory=dict)
    """:attr:`VehicleMetrics.intended_tracking_m` over every UAS' samples [m]."""

    def to_dict(self) -> dict:
        """JSON-ready mapping."""
        return asdict(self)

    def comparable(self) -> dict:
        """The metrics without wall-clock figures (equal for a bag and its replay)."""
        d = self.to_dict()
        d.pop("timing")
        return d


def _flown_at(times: np.ndarray, pos: np.ndarray, t: np.ndarray) -> np.ndarray | None:
    """(K, 3) positions linearly interpolated at ``t`` [s]; None outside the samples."""
    if times.size < 2 or t[0] < times[0] - 1e-9 or t[-1] > times[-1] + 1e-9:
        return None
    return np.column_stack([np.interp(t, times, pos[:, i]) for i in range(3)])


def _setpoint_figures(sent: dict, stamps: np.ndarray, pos: np.ndarray):
    """(largest setpoint acceleration, largest setpoint - flown distance) of one UAS."""
    if not sent:
        return None, None
    t = np.array(sorted(sent), dtype=np.int64)
    sp = np.array([sent[k] for k in t], dtype=float)
    accel = float(np.abs(sp[:, 3:6]).max())
    covered = (t >= stamps[0]) & (t <= stamps[-1])
    flown = _flown_at(stamps * 1e-9, pos, t[covered] * 1e-9) if covered.any() else None
    if flown is None:
        return accel, None
    return accel, float(np.abs(flown - sp[covered, 0:3]).max())


def _intended_errors(sent: list, stamps: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """Flown - intended distances [m] at the odometry samples a sent look-ahead covers.

    ``sent``: (stamp [ns], sequence, ZohTrajectory) of each intended look-ahead; a sample
    is compared with the newest one sent by its stamp.
    """
    if not sent:
        return np.zeros(0)
    sent = sorted(sent, key=lambda s: (s[0], s[1]))
    sent_at = np.array([s[0] for s in sent], dtype=np.int64)
    newest = np.searchsorted(sent_at, stamps, side="right") - 1
    errors = []
    for k in np.flatnonzero(newest >= 0):
        traj = sent[newest[k]][2]
        t = stamps[k] * 1e-9
        if traj.t0 - 1e-9 <= t <= traj.end_time + 1e-9:
            errors.append(np.abs(pos[k] - traj.sample(t)[0]).max())
    return np.array(errors)


def _load_mission(mission):
    if mission is None or hasattr(mission, "uas"):
        return mission
    from l2f_planner.mission import load_mission

    return load_mission(mission)


def _check_mission_fits(mission, uas_ids: list[int], plans: dict) -> None:
    """Raise unless ``mission`` has the bag's vehicles and its plans' dt and N."""
    ids = sorted(int(i) for i in mission.uas_ids)
    if ids != uas_ids:
        raise ValueError(f"mission {mission.name}: its vehicles {ids} are not the bag's {uas_ids}")
    for uas, plan in sorted(plans.items()):
        n = len(plan.positions) - 1
        if n != mission.n_steps or abs(float(plan.dt) - mission.dt) > 1e-9:
            raise ValueError(
                f"mission {mission.name}: dt {mission.dt:g} s and N {mission.n_steps} are not "
                f"uas {uas}'s plan's {float(plan.dt):g} s and {n}"
            )


def analyze_bag(path, *, delta: float | None = None, mission=None, typestore=None) -> BagMetrics:
    """Metrics of a run's bag.

    Parameters
    ----------
    path : path
        rosbag2 directory.
    delta : float, optional
        Separation [m]; default: the ``delta`` of the run info the simulator recorded
        (``sim_started`` event), else 0.1.
    mission : Mission or path, optional
        Mission whose formulas give the flown robustness; default: the mission document
        the simulator recorded in its run info (``sim_started`` event), if any. One given
        must have the bag's vehicles and its plans' dt and N (``ValueError`` otherwise).
    typestore : optional
        Default: :func:`l2f_sim.bag.bag_typestore` of the bag (the definitions it was
        recorded with).
    """
    if delta is not None and (not np.isfinite(delta) or delta <= 0.0):
        raise ValueError(f"delta must be a finite number > 0 [m], got {delta}")
    given = _load_mission(mission)
    store = typestore if typestore is not None else bag_typestore(path)
    odom: dict[int, dict[int, tuple]] = defaultdict(dict)
    plans: dict[int, object] = {}
    events: list = []
    # per UAS: stamp [ns] -> (position, acceleration) of the setpoint
    setpoints: dict[int, dict[int, tuple]] = defaultdict(dict)
    intended: dict[int, list] = defaultdict(list)  # per UAS: (stamp, sequence, trajectory)
    lookaheads: Counter = Counter()
    topics: Counter = Counter()
    first_rx = last_rx = None
    for m in read_bag(path, store):
        topics[m.topic] += 1
        first_rx = m.stamp_ns if first_rx is None else first_rx
        last_rx = m.stamp_ns
        if (hit := _ODOM.match(m.topic)) is not None:
            p = m.msg.pose.pose.position
            odom[int(hit.group(1))].setdefault(_stamp_ns(m.msg.header.stamp), (p.x, p.y, p.z))
        elif (hit := _PLAN.match(m.topic)) is not None:
            plans[int(hit.group(1))] = m.msg
        elif (hit := _SETPOINT.match(m.topic)) is not None:
            p, a = m.msg.position, m.msg.acceleration
            setpoints[int(hit.group(1))].setdefault(
                _stamp_ns(m.msg.header.stamp), (p.x, p.y, p.z, a.x, a.y, a.z)
            )
        elif (hit := _INTENDED.match(m.topic)) is not None:
            la = m.msg
            states = np.column_stack(  # float32 on the wire
                [np.reshape(la.positions, (-1, 3)), np.reshape(la.velocities, (-1, 3))]
            ).astype(float)
            try:
                traj = ZohTrajectory(_stamp_ns(la.t0) * 1e-9, float(la.dt), states)
            except ValueError:
                continue  # not a trajectory (the simulator rejected it too)
            intended[int(hit.group(1))].append((_stamp_ns(la.header.stamp), la.sequence, traj))
        elif m.topic == "/l2f/events":
            events.append(m.msg)
        elif m.topic == "/l2f/lookahead":
            lookaheads[str(m.msg.uas_id)] += 1

    run_info: dict = {}
    sim_summary: dict = {}
    for e in events:
        if e.code in ("sim_started", "sim_finished"):
            try:
                parsed = json.loads(e.detail) if e.detail else {}
            except json.JSONDecodeError:
                parsed = {"detail": e.detail}
            if e.code == "sim_started":
                run_info = parsed
            else:
                sim_summary = parsed
    if delta is None:
        delta = float(run_info.get("delta", 0.1))
    mission = given
    if given is not None:
        _check_mission_fits(given, sorted(set(odom) | set(plans)), plans)
    elif isinstance(run_info.get("mission"), dict):
        from l2f_planner.mission import parse_mission

        mission = parse_mission(run_info["mission"])
    formulas = {u.uas_id: u.formula for u in mission.uas} if mission is not None else {}

    series = {}
    for uas, samples in sorted(odom.items()):
        stamps = np.array(sorted(samples), dtype=np.int64)
        series[uas] = (stamps, np.array([samples[s] for s in stamps], dtype=float))

    pairs = []
    for a, b in itertools.combinations(sorted(series), 2):
        common, ia, ib = np.intersect1d(series[a][0], series[b][0], return_indices=True)
        if common.size == 0:
            continue
        z = series[a][1][ia] - series[b][1][ib]
        sep = np.abs(z).max(axis=1)
        k = int(np.argmin(sep))
        low, when = float(sep[k]), float(common[k] * 1e-9)
        gap = 0.0
        if common.size > 1:
            chord, s = chord_minima(z[:-1], z[1:])
            j = int(np.argmin(chord))
            if chord[j] < low:
                low = float(chord[j])
                when = float((common[j] + s[j] * (common[j + 1] - common[j])) * 1e-9)
            gap = float(np.diff(common).max() * 1e-9)
        pairs.append(
            PairSeparation(
                a,
                b,
                low,
                when,
                int(common.size),
                int(np.sum(sep < delta)),
                float(sep[k]),
                gap,
            )
        )

    vehicles = []
    all_errors = []
    for uas, (stamps, pos) in series.items():
        errors = _intended_errors(intended.get(uas, []), stamps, pos)
        all_errors.append(errors)
        plan = plans.get(uas)
        rho_plan = rho_flown = dev = inside = None
        if plan is not None and len(plan.positions) >= 2:
            rho_plan = float(plan.rho)
            planned = np.array([[q.x, q.y, q.z] for q in plan.positions])
            t = _stamp_ns(plan.t0) * 1e-9 + plan.dt * np.arange(planned.shape[0])
            flown = _flown_at(stamps * 1e-9, pos, t)
            if flown is not None:
                dev = float(np.abs(flown - planned).max())
                inside = bool(dev <= rho_plan)
                if uas in formulas:
                    from l2f_planner.robustness import robustness

                    rho_flown = float(robustness(formulas[uas], flown))
        vehicles.append(
            VehicleMetrics(
                uas,
                int(stamps.size),
                float(stamps[0] * 1e-9),
                float(stamps[-1] * 1e-9),
                rho_plan,
                rho_flown,
                dev,
                inside,
                float(pos[:, 2].min()),
                *_setpoint_figures(setpoints.get(uas, {}), stamps, pos),
                _percentiles(errors),
            )
        )

    collisions = tuple(
        {
            "time_s": _stamp_ns(e.header.stamp) * 1e-9,
            "uas_a": int(e.uas_id),
            "uas_b": int(e.peer_id),
            "penetration_m": float(e.value),
        }
        for e in events
        if e.code == "collision"
    )
    min_sep = min((p.min_separation_m for p in pairs), default=None)
    sim_end = max((v.last_s for v in vehicles), default=None)
    wall = (last_rx - first_rx) * 1e-9 if first_rx is not None else None
    missed = {}
    for uas, sent in sorted(setpoints.items()):
        t = np.array(sorted(sent), dtype=float) * 1e-9
        gaps = np.round(np.diff(t) / CYCLE_S)
        lost = int(np.sum(np.where(np.diff(t) > 1.5 * CYCLE_S, gaps - 1, 0)))
        cycles = int(round((t[-1] - t[0]) / CYCLE_S)) + 1 if t.size else 0
        missed[str(uas)] = {
            "cycles": cycles,
            "missed": lost,
            "share": lost / cycles if cycles else 0.0,
        }
    latency_events = [e for e in events if e.code == "resolution_latency"]
    latency = _percentiles([e.value for e in latency_events])
    after_hold = _percentiles([e.value - _held_s(e.detail) for e in latency_events])
    duration = _percentiles([e.value for e in events if e.code == "conflict_duration"])
    return BagMetrics(
        delta=float(delta),
        vehicles=tuple(vehicles),
        pairs=tuple(pairs),
        min_separation_m=min_sep,
        separation_below_delta=None if min_sep is None else bool(min_sep < delta),
        collisions=collisions,
        event_counts=dict(sorted(Counter(e.code for e in events).items())),
        lookahead_counts=dict(sorted(lookaheads.items())),
        topic_counts=dict(sorted(topics.items())),
        sim_time_s=sim_end,
        run_info=run_info,
        timing={
            "simulator": sim_summary,
            "recorded_wall_span_s": wall,
            "real_time_factor": (sim_end / wall) if wall and sim_end else None,
        },
        missed_cycles=missed,
        resolution_latency_s=latency,
        resolution_latency_after_hold_s=after_hold,
        conflict_duration_s=duration,
        intended_tracking_m=_percentiles(np.concatenate(all_errors) if all_errors else []),
    )


HELD_IN_HOST = re.compile(r"held in the host (\d+(?:\.\d+)?) ms")
"""How a CA-MPC node's ``resolution_latency`` detail gives the time the revealing
look-ahead waited in its host before the UAS' check (0 where a bag's detail lacks it)."""


def _held_s(detail: str) -> float:
    found = HELD_IN_HOST.search(detail)
    return float(found.group(1)) * 1e-3 if found else 0.0


def _percentiles(values) -> dict:
    """``count``, ``p50``, ``p99``, ``max`` of ``values`` (empty when there are none)."""
    a = np.asarray(values, dtype=float)
    if not a.size:
        return {}
    return {
        "count": int(a.size),
        "p50": float(np.percentile(a, 50)),
        "p99": float(np.percentile(a, 99)),
        "max": float(a.max()),
    }


def format_metrics(m: BagMetrics) -> str:
    """A few human-readable lines."""
    lines = [f"delta {m.delta:g} m; simulated time {m.sim_time_s} s"]
    for p in m.pairs:
        lines.append(
            f"  pair {p.uas_a}-{p.uas_b}: min separation {p.min_separation_m:.3f} m "
            f"at t={p.time_s:.2f} s ({p.min_sampled_separation_m:.3f} m at the samples; "
            f"{p.samples_below_delta}/{p.samples} samples below delta)"
        )
    for v in m.vehicles:
        rho = "n/a" if v.rho_flown is None else f"{v.rho_flown:.3f}"
        dev = "n/a" if v.max_deviation_m is None else f"{v.max_deviation_m:.3f}"
        plan = "n/a" if v.rho_plan is None else f"{v.rho_plan:.3f}"
        line = (
            f"  uas {v.uas_id}: {v.odom_samples} odom samples, rho plan {plan} m, rho flown "
            f"{rho} m, max deviation from the plan {dev} m, lowest altitude "
            f"{v.min_altitude_m:.3f} m"
        )
        if v.max_setpoint_accel is not None:
            line += f", max setpoint accel {v.max_setpoint_accel:.1f} m/s^2"
        if v.max_tracking_error_m is not None:
            line += f", max tracking error {v.max_tracking_error_m:.3f} m"
        if v.intended_tracking_m:
            line += f", vs intended p99 {v.intended_tracking_m['p99'] * 1e3:.1f} mm"
        lines.append(line)
    lines.append(f"collisions: {len(m.collisions)}; events: {m.event_counts}")
    lines.append(f"look-aheads per uas: {m.lookahead_counts}")
    if m.intended_tracking_m:
        e = m.intended_tracking_m
        lines.append(
            f"tracking error vs the intended look-ahead: p50 {e['p50'] * 1e3:.1f} mm, "
            f"p99 {e['p99'] * 1e3:.1f} mm, max {e['max'] * 1e3:.1f} mm over {e['count']} samples"
        )
    if m.missed_cycles:
        missed = sum(c["missed"] for c in m.missed_cycles.values())
        total = sum(c["cycles"] for c in m.missed_cycles.values())
        lines.append(f"setpoint cycles missed: {missed} of {total}")
    if m.resolution_latency_s:
        lat = m.resolution_latency_s
        lines.append(
            f"resolution latency (conflict revealed -> revision adopted, wall clock): "
            f"p50 {lat['p50'] * 1e3:.1f} ms, p99 {lat['p99'] * 1e3:.1f} ms over {lat['count']}"
        )
        own = m.resolution_latency_after_hold_s
        lines.append(
            f"  of which after the host held the look-ahead (from the UAS' own check): "
            f"p50 {own['p50'] * 1e3:.1f} ms, p99 {own['p99'] * 1e3:.1f} ms"
        )
    if m.conflict_duration_s:
        dur = m.conflict_duration_s
        lines.append(
            f"conflict duration (first exchange -> adoption, retries included, wall clock): "
            f"p50 {dur['p50'] * 1e3:.1f} ms, p99 {dur['p99'] * 1e3:.1f} ms over {dur['count']}"
        )
    return "\n".join(lines)
