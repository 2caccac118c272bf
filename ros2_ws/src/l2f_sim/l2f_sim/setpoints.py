"""Setpoints a :class:`~l2f_sim.world.FleetWorld` holds per vehicle, and what it tracks.

:class:`HeldSetpoints` keeps, per vehicle, the last accepted full-state setpoint (position,
velocity, acceleration, jerk feed-forward, yaw, arrival time) or a trajectory to follow.
A row with a NaN or an infinity is rejected and counted, the vehicle keeps its previous
setpoint. :meth:`HeldSetpoints.commanded` gives what the controller tracks at a control
tick: the held setpoint as sent (zero-order hold) or extrapolated along its derivatives
for at most ``SimConfig.extrapolation_horizon_s``; a followed trajectory is sampled at the
tick, its horizontal acceleration ``lateral_lead_s`` ahead (the attitude loop's lag).
"""

from __future__ import annotations

import numpy as np

from .config import SetpointHold, SimConfig
from .trajectory import ZohTrajectory


def as_rows(value, rows: int, cols: int, name: str) -> np.ndarray:
    """``value`` as a float (rows, cols) array (``cols == 0``: (rows,)); ValueError naming it."""
    arr = np.asarray(value, dtype=float)
    if cols == 0:
        if arr.shape != (rows,):
            raise ValueError(f"{name} must have shape ({rows},), got {arr.shape}")
    elif arr.shape != (rows, cols):
        raise ValueError(f"{name} must have shape ({rows}, {cols}), got {arr.shape}")
    return arr


class HeldSetpoints:
    """Per-vehicle held setpoints and followed trajectories.

    Parameters
    ----------
    positions : (N, 3) array
        Initial position setpoints [m, ENU] (the spawn positions: held at rest).
    yaws : (N,) array
        Initial yaw setpoints [rad].
    time_s : float
        Arrival time of the initial setpoints [s, simulated].
    config : SimConfig
        Setpoint hold, extrapolation horizon and jerk estimation.
    lead_s : float
        Horizontal acceleration preview of a followed trajectory [s].

    Attributes
    ----------
    pos, vel, acc, jerk : (N, 3) arrays
        Held position [m], velocity [m/s], acceleration [m/s^2] and jerk [m/s^3].
    yaw : (N,) array
        Held yaw [rad].
    time : (N,) array
        When each held setpoint arrived [s].
    rejections : (N,) int array
        Rows rejected (non-finite) per vehicle so far.
    following : (N,) bool array
        Vehicles flying a trajectory.
    """

    def __init__(
        self,
        positions: np.ndarray,
        yaws: np.ndarray,
        time_s: float,
        config: SimConfig,
        lead_s: float,
    ) -> None:
        n = positions.shape[0]
        self.config = config
        self.lead_s = lead_s
        self.pos = positions.copy()
        self.vel = np.zeros((n, 3))
        self.acc = np.zeros((n, 3))
        self.jerk = np.zeros((n, 3))
        self.yaw = yaws.copy()
        self.time = np.full(n, time_s)
        self.rejections = np.zeros(n, dtype=np.int64)
        self.trajectories: list[ZohTrajectory | None] = [None] * n
        self.following = np.zeros(n, dtype=bool)

    def accept(
        self, idx: np.ndarray, now: float, positions, velocities, accelerations, yaws, jerks
    ) -> tuple[np.ndarray, np.ndarray]:
        """Hold the finite rows of new setpoints for vehicles ``idx`` at time ``now`` [s].

        Missing velocities and accelerations are zero, a missing yaw keeps the held one,
        missing jerks are zero or (``SimConfig.estimate_jerk``) the backward difference of
        consecutive accelerations. Vehicles that get a setpoint stop following.

        Returns
        -------
        (K,) bool array, True where the row was finite; the indices now holding it.

        Raises
        ------
        ValueError
            On wrong shapes.
        """
        k = idx.size
        rows = np.empty((k, 13))  # [p, v, a, yaw, j] per vehicle; one finiteness test
        rows[:, 0:3] = as_rows(positions, k, 3, "positions")
        rows[:, 3:6] = 0.0 if velocities is None else as_rows(velocities, k, 3, "velocities")
        rows[:, 6:9] = (
            0.0 if accelerations is None else as_rows(accelerations, k, 3, "accelerations")
        )
        rows[:, 9] = self.yaw[idx] if yaws is None else as_rows(yaws, k, 0, "yaws")
        if jerks is not None:
            rows[:, 10:13] = as_rows(jerks, k, 3, "jerks")
        elif self.config.estimate_jerk:
            # Backward difference of the accelerations of consecutive setpoints; none
            # across a gap longer than the extrapolation horizon (a stream restart).
            gap = (now - self.time[idx])[:, None]
            fresh = (gap > 0.0) & (gap <= self.config.extrapolation_horizon_s)
            rows[:, 10:13] = np.where(
                fresh, (rows[:, 6:9] - self.acc[idx]) / np.where(fresh, gap, 1.0), 0.0
            )
            same_time = gap[:, 0] <= 0.0  # a re-send at the same instant keeps the estimate
            rows[same_time, 10:13] = self.jerk[idx[same_time]]
        else:
            rows[:, 10:13] = 0.0
        good = np.isfinite(rows).all(axis=1)
        self.rejections[idx] += ~good
        ok = idx if good.all() else idx[good]
        rows = rows[good] if ok is not idx else rows
        self.pos[ok] = rows[:, 0:3]
        self.vel[ok] = rows[:, 3:6]
        self.acc[ok] = rows[:, 6:9]
        self.jerk[ok] = rows[:, 10:13]
        self.yaw[ok] = rows[:, 9]
        self.time[ok] = now
        self.stop_following(ok)
        return good, ok

    def follow(self, k: int, trajectory: ZohTrajectory) -> None:
        """Vehicle ``k`` flies ``trajectory`` from the next control tick."""
        self.trajectories[k] = trajectory
        self.following[k] = True

    def stop_following(self, idx: np.ndarray) -> None:
        """Vehicles ``idx`` no longer follow a trajectory."""
        if self.following[idx].any():
            self.following[idx] = False
            for k in idx.tolist():
                self.trajectories[k] = None

    def commanded(self, now: float):
        """What the controller tracks at a control tick at ``now`` [s].

        Returns
        -------
        positions, velocities, accelerations (N, 3) and jerks (N, 3) or None (no jerk
        feed-forward anywhere); arrays that are the held ones unless a hold or a
        followed trajectory changed them.
        """
        sp_pos, sp_vel, sp_acc = self.pos, self.vel, self.acc
        sp_jerk = self.jerk if self.jerk.any() else None
        if self.config.setpoint_hold is SetpointHold.EXTRAPOLATE:
            age = now - self.time
            stale = (age > self.config.extrapolation_horizon_s)[:, None]
            tau = np.minimum(age, self.config.extrapolation_horizon_s)[:, None]
            if sp_jerk is None:
                sp_pos = sp_pos + tau * (sp_vel + tau * (0.5 * sp_acc))
                sp_vel = np.where(stale, 0.0, sp_vel + sp_acc * tau)
                sp_acc = np.where(stale, 0.0, sp_acc)
            else:
                sp_pos = sp_pos + tau * (sp_vel + tau * (0.5 * sp_acc + tau * sp_jerk / 6.0))
                sp_vel = np.where(stale, 0.0, sp_vel + tau * (sp_acc + 0.5 * tau * sp_jerk))
                sp_acc = np.where(stale, 0.0, sp_acc + tau * sp_jerk)
                sp_jerk = np.where(stale, 0.0, sp_jerk)
        if self.following.any():
            sp_pos, sp_vel, sp_acc = sp_pos.copy(), sp_vel.copy(), sp_acc.copy()
            if sp_jerk is not None:
                sp_jerk = sp_jerk.copy()
            for k in np.flatnonzero(self.following).tolist():
                traj = self.trajectories[k]
                sp_pos[k], sp_vel[k], sp_acc[k] = traj.sample(now)
                sp_acc[k, :2] = traj.acceleration(now + self.lead_s)[:2]
                if sp_jerk is not None:
                    sp_jerk[k] = 0.0
        return sp_pos, sp_vel, sp_acc, sp_jerk
