"""Conversions between l2f_interfaces messages and the core's numpy types, written once."""

from __future__ import annotations

import array

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Vector3
from l2f_interfaces.msg import LookAhead, MissionPlan, ResolutionOutcome, ResolutionProposal

from l2f_core.geometry import NUM_FACES
from l2f_deconflict.case import ConflictCase
from l2f_deconflict.protocol import LookAheadData, Outcome, OutcomeCode, Proposal, Source

NANOSECONDS = 1_000_000_000


def time_to_seconds(stamp: Time, field: str = "stamp") -> float:
    """ROS time -> seconds (float); a time before 0 or a nanosec of 1e9 or more raises.

    Neither comes from a clock (rclpy refuses negative times); a receiver that took one
    would place a look-ahead or an adoption decades away from every other step.
    """
    if stamp.sec < 0 or stamp.nanosec >= NANOSECONDS:
        raise ValueError(
            f"{field} must be >= 0 with nanosec < 1e9, got sec {stamp.sec} nanosec {stamp.nanosec}"
        )
    return stamp.sec + stamp.nanosec * 1e-9


def seconds_to_time(seconds: float) -> Time:
    """Seconds (float, >= 0) -> ROS time."""
    total = int(round(seconds * NANOSECONDS))
    return Time(sec=total // NANOSECONDS, nanosec=total % NANOSECONDS)


def points_to_array(points, field: str) -> np.ndarray:
    """Sequence of Point/Vector3 -> (K, 3) array; non-finite values raise naming ``field``."""
    arr = np.array([[p.x, p.y, p.z] for p in points], dtype=float).reshape(-1, 3)
    if not np.all(np.isfinite(arr)):
        k = int(np.argwhere(~np.isfinite(arr))[0][0])
        raise ValueError(f"{field}[{k}] is not finite: {arr[k].tolist()}")
    return arr


def flat_to_array(values, field: str) -> np.ndarray:
    """Flat row-major ``float32[]``/``float64[]`` field -> (K, 3) float64 array.

    A length that is no multiple of 3, or a non-finite value, raises naming ``field`` (and
    the step of the first non-finite value).
    """
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 1 or arr.size % 3:
        raise ValueError(f"{field} must hold 3 values per step, got {arr.size} values")
    arr = arr.reshape(-1, 3)
    if not np.all(np.isfinite(arr)):
        k = int(np.argwhere(~np.isfinite(arr))[0][0])
        raise ValueError(f"{field}[{k}] is not finite: {arr[k].tolist()}")
    return arr


def array_to_flat(arr: np.ndarray) -> array.array:
    """(K, 3) array -> the flat ``float32[]`` value of a look-ahead field (one copy)."""
    return array.array("f", np.ascontiguousarray(arr, dtype=np.float32).tobytes())


def trimmed_tube_centers(centers: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """The (M, 3) float32 prefix of ``centers`` a LookAhead carries.

    From step M on the centres equal the positions as sent (float32), so the receiver
    takes them from the positions (:func:`lookahead_tube_centers`): a UAS flying its plan
    sends none.
    """
    c32 = np.asarray(centers, dtype=np.float32)
    differ = np.flatnonzero(np.any(c32 != np.asarray(positions, dtype=np.float32), axis=1))
    return c32[: differ[-1] + 1 if differ.size else 0]


def array_to_points(arr: np.ndarray) -> list[Point]:
    """(K, 3) array -> list of Point."""
    return [Point(x=float(a), y=float(b), z=float(c)) for a, b, c in np.asarray(arr)]


def array_to_vectors(arr: np.ndarray) -> list[Vector3]:
    """(K, 3) array -> list of Vector3."""
    return [Vector3(x=float(a), y=float(b), z=float(c)) for a, b, c in np.asarray(arr)]


def lookahead_states(msg: LookAhead, name: str = "lookahead") -> np.ndarray:
    """(N+1, 6) intended states of a look-ahead; shape problems raise naming the field."""
    p = flat_to_array(msg.positions, f"{name}.positions")
    v = flat_to_array(msg.velocities, f"{name}.velocities")
    if p.shape[0] < 2:
        raise ValueError(f"{name}.positions has {p.shape[0]} steps, need at least 2")
    if v.shape != p.shape:
        raise ValueError(
            f"{name}.velocities has {v.shape[0]} steps but positions has {p.shape[0]}"
        )
    return np.hstack([p, v])


def lookahead_tube_centers(msg: LookAhead, name: str = "lookahead") -> np.ndarray:
    """(N+1, 3) mission-plan positions the tube is built on.

    The message holds those of the first M steps (M <= N+1); the later ones are the
    positions (a fresh float64 array: the message's are float32).
    """
    positions = flat_to_array(msg.positions, f"{name}.positions")
    if len(msg.tube_centers) == 0:
        return positions
    centers = flat_to_array(msg.tube_centers, f"{name}.tube_centers")
    if centers.shape[0] > positions.shape[0]:
        raise ValueError(
            f"{name}.tube_centers has {centers.shape[0]} steps, positions {positions.shape[0]}"
        )
    positions[: centers.shape[0]] = centers
    return positions


def make_lookahead(
    *,
    uas_id: int,
    priority: int,
    sequence: int,
    source: int,
    t0: float,
    dt: float,
    rho: float,
    validity: float,
    states: np.ndarray,
    tube_centers: np.ndarray | None,
    frame_id: str,
    stamp: Time,
) -> LookAhead:
    """Build a LookAhead from (N+1, 6) states [m, m/s] and optional (N+1, 3) tube centres.

    None: the centres are the positions. Only the steps up to the last whose centre
    differs from its position are sent (:func:`trimmed_tube_centers`).
    """
    msg = LookAhead()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.uas_id = int(uas_id)
    msg.priority = int(priority)
    msg.sequence = int(sequence) & 0xFFFFFFFF
    msg.source = int(source)
    msg.t0 = seconds_to_time(t0)
    msg.dt = float(dt)
    msg.rho = float(rho)
    msg.validity = float(validity)
    msg.positions = array_to_flat(states[:, 0:3])
    msg.velocities = array_to_flat(states[:, 3:6])
    if tube_centers is not None:
        msg.tube_centers = array_to_flat(trimmed_tube_centers(tube_centers, states[:, 0:3]))
    return msg


def case_from_lookaheads(low: LookAhead, high: LookAhead, delta: float) -> ConflictCase:
    """ConflictCase (UAS 1 = ``low``, the lower-priority UAS) from two aligned look-aheads.

    The case's planned states are the look-aheads' intended trajectories; both must share
    dt, t0 and length (the sender aligns them), otherwise ValueError names the mismatch.
    """
    x_low = lookahead_states(low, "low")
    x_high = lookahead_states(high, "high")
    if x_low.shape != x_high.shape:
        raise ValueError(f"low has {x_low.shape[0]} steps but high has {x_high.shape[0]}")
    for name, value in (("low.dt", low.dt), ("delta", delta)):
        if not np.isfinite(value) or value <= 0.0:
            raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    for name, value in (("low.rho", low.rho), ("high.rho", high.rho)):
        if not np.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value!r}")
    if not abs(low.dt - high.dt) <= 1e-9:
        raise ValueError(f"low.dt {low.dt} differs from high.dt {high.dt}")
    t_low, t_high = time_to_seconds(low.t0, "low.t0"), time_to_seconds(high.t0, "high.t0")
    if abs(t_low - t_high) > 1e-6:
        raise ValueError(f"low.t0 {t_low} differs from high.t0 {t_high}")
    return ConflictCase(x1=x_low, x2=x_high, rho1=low.rho, rho2=high.rho, delta=delta, dt=low.dt)


def plan_arrays(msg: MissionPlan) -> tuple[float, float, np.ndarray]:
    """(t0 [s], dt [s], (K, 6) states) of a MissionPlan; bad content raises ValueError."""
    p = points_to_array(msg.positions, "plan.positions")
    v = points_to_array(msg.velocities, "plan.velocities")
    if p.shape[0] < 2 or v.shape != p.shape:
        raise ValueError(f"plan has {p.shape[0]} positions and {v.shape[0]} velocities")
    if not np.isfinite(msg.dt) or msg.dt <= 0.0:
        raise ValueError(f"plan.dt must be > 0, got {msg.dt}")
    return time_to_seconds(msg.t0, "plan.t0"), float(msg.dt), np.hstack([p, v])


# --- the pairwise protocol (l2f_deconflict.protocol) ------------------------------------


def lookahead_name(msg: LookAhead) -> str:
    """How errors about a peer's look-ahead name it."""
    return f"lookahead[uas {msg.uas_id}]"


def lookahead_to_data(msg: LookAhead, name: str = "lookahead") -> LookAheadData:
    """LookAhead -> :class:`LookAheadData`; shape or value problems raise naming the field."""
    if msg.uas_id == 0:  # ids are > 0 everywhere (the nodes' uas_id parameter refuses 0)
        raise ValueError(f"{name}.uas_id must be > 0, got 0")
    states = lookahead_states(msg, name)
    centers = lookahead_tube_centers(msg, name)
    for field_name in ("dt", "rho", "validity"):
        v = getattr(msg, field_name)
        # rho < 0 is a plan that does not meet its mission (an empty tube), not an error.
        if not np.isfinite(v) or (field_name != "rho" and v <= 0.0):
            what = "finite" if field_name == "rho" else "finite and > 0"
            raise ValueError(f"{name}.{field_name} must be {what}, got {v!r}")
    return LookAheadData(
        uas_id=int(msg.uas_id),
        priority=int(msg.priority),
        sequence=int(msg.sequence),
        source=Source(int(msg.source)) if msg.source in (0, 1) else Source.REVISED,
        t0=time_to_seconds(msg.t0, f"{name}.t0"),
        dt=float(msg.dt),
        rho=float(msg.rho),
        validity=float(msg.validity),
        states=states,
        tube_centers=centers,
    )


def data_to_lookahead(data: LookAheadData, frame_id: str, stamp: Time) -> LookAhead:
    """:class:`LookAheadData` -> LookAhead (tube centres where they differ from the positions)."""
    return make_lookahead(
        uas_id=data.uas_id,
        priority=data.priority,
        sequence=data.sequence,
        source=int(data.source),
        t0=data.t0,
        dt=data.dt,
        rho=data.rho,
        validity=data.validity,
        states=data.states,
        tube_centers=data.tube_centers,
        frame_id=frame_id,
        stamp=stamp,
    )


def proposal_to_msg(p: Proposal, frame_id: str, stamp: Time) -> ResolutionProposal:
    """:class:`Proposal` -> ResolutionProposal."""
    msg = ResolutionProposal()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.from_uas = int(p.from_uas)
    msg.to_uas = int(p.to_uas)
    msg.exchange_id = int(p.exchange_id)
    msg.from_lookahead_sequence = int(p.from_lookahead_sequence) & 0xFFFFFFFF
    msg.to_lookahead_sequence = int(p.to_lookahead_sequence) & 0xFFFFFFFF
    msg.apply_at = seconds_to_time(p.apply_at)
    msg.decisions = [int(d) for d in p.decisions]
    msg.policy = str(p.policy)
    msg.slack = float(p.slack)
    msg.needs_peer = bool(p.needs_peer)
    msg.adopted = bool(p.adopted)
    msg.revised = data_to_lookahead(p.revised, frame_id, stamp)
    return msg


def msg_to_proposal(msg: ResolutionProposal) -> Proposal:
    """ResolutionProposal -> :class:`Proposal`; bad content raises ValueError."""
    if not np.isfinite(msg.slack) and not np.isinf(msg.slack):
        raise ValueError(f"proposal.slack is not a number: {msg.slack!r}")
    decisions = np.array(list(msg.decisions), dtype=np.int64)
    unknown = np.flatnonzero(decisions >= NUM_FACES)
    if unknown.size:
        k = int(unknown[0])
        raise ValueError(
            f"proposal.decisions[{k}] must be a SeparationFace 0..{NUM_FACES - 1}, "
            f"got {decisions[k]}"
        )
    return Proposal(
        from_uas=int(msg.from_uas),
        to_uas=int(msg.to_uas),
        exchange_id=int(msg.exchange_id),
        from_lookahead_sequence=int(msg.from_lookahead_sequence),
        to_lookahead_sequence=int(msg.to_lookahead_sequence),
        apply_at=time_to_seconds(msg.apply_at, "proposal.apply_at"),
        decisions=decisions,
        policy=str(msg.policy),
        slack=float(msg.slack),
        needs_peer=bool(msg.needs_peer),
        adopted=bool(msg.adopted),
        revised=lookahead_to_data(msg.revised, "proposal.revised"),
    )


def outcome_to_msg(o: Outcome, frame_id: str, stamp: Time) -> ResolutionOutcome:
    """:class:`Outcome` -> ResolutionOutcome (``revised`` empty when there is none)."""
    msg = ResolutionOutcome()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.from_uas = int(o.from_uas)
    msg.to_uas = int(o.to_uas)
    msg.exchange_id = int(o.exchange_id)
    msg.apply_at = seconds_to_time(o.apply_at)
    msg.outcome = int(o.outcome)
    msg.slack = float(o.slack)
    msg.min_separation = float(o.min_separation)
    if o.revised is not None:
        msg.revised = data_to_lookahead(o.revised, frame_id, stamp)
    return msg


def msg_to_outcome(msg: ResolutionOutcome) -> Outcome:
    """ResolutionOutcome -> :class:`Outcome`; bad content raises ValueError."""
    if msg.outcome > OutcomeCode.REJECTED:
        raise ValueError(f"outcome.outcome must be 0..4, got {msg.outcome}")
    for field_name in ("slack", "min_separation"):  # inf is a value (no separation found)
        if np.isnan(getattr(msg, field_name)):
            raise ValueError(f"outcome.{field_name} is not a number: nan")
    revised = None
    if len(msg.revised.positions) > 0:
        revised = lookahead_to_data(msg.revised, "outcome.revised")
    return Outcome(
        from_uas=int(msg.from_uas),
        to_uas=int(msg.to_uas),
        exchange_id=int(msg.exchange_id),
        apply_at=time_to_seconds(msg.apply_at, "outcome.apply_at"),
        outcome=OutcomeCode(int(msg.outcome)),
        slack=float(msg.slack),
        min_separation=float(msg.min_separation),
        revised=revised,
    )
