"""A fleet of simulated Crazyflie 2.x vehicles in one headless PyBullet world.

Typical use by a simulator node (simulated time only; nothing here reads a wall clock)::

    world = FleetWorld(initial_positions, vehicle_ids=[1, 2, 3])
    while running:
        rejected = world.set_setpoints(p_sp, v_sp, a_sp)   # (N,) bool, NaN rows kept out
        result = world.step(0.1)                            # advance 0.1 s of sim time
        state = world.state()                               # FleetState, arrays (N, ...)
        for event in result.collisions: ...                 # vehicle-vehicle contacts

Per physics step the world applies the rotor forces of every vehicle (held in the body
frame over a control period, re-applied each step because PyBullet clears external
forces after a step), steps PyBullet and checks contacts of the vehicle pairs that are
close enough to touch. Per control tick it reads all states and runs the vectorised
:class:`l2f_sim.controller.CascadedController`.

By default the controller tracks each setpoint as sent until the next one (faithful to
a full-state setpoint stream). For 10 Hz streams,
``SimConfig(setpoint_hold=SetpointHold.EXTRAPOLATE, estimate_jerk=True)`` tracks about
seven times tighter (1 m min-jerk flight in 4 s: 2.6 mm instead of 19.8 mm, inf-norm).
A vehicle handed a whole trajectory (:meth:`FleetWorld.set_trajectory`, an onboard
follower fed its CA-MPC's look-ahead) has it evaluated at every control tick, its
horizontal acceleration ``SimConfig.lateral_lead_s`` ahead.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as p

from .aero import (
    downwash_force_world,
    drag_force_body,
    ground_effect_clip_height,
    ground_effect_thrust,
)
from .assets import urdf_path
from .config import ForceModel, SetpointHold, SimConfig
from .controller import CascadedController, ControllerGains
from .mixer import Mixer
from .params import CrazyflieParams
from .rotations import quat_to_matrix, yaw_of_matrix, yaw_to_quat
from .state import CollisionEvent, FleetState
from .trajectory import ZohTrajectory

_ZERO3 = [0.0, 0.0, 0.0]


@dataclass(frozen=True)
class StepResult:
    """Outcome of :meth:`FleetWorld.step`."""

    time_s: float
    """Simulated time at the end of the step [s]."""
    collisions: tuple[CollisionEvent, ...]
    """Vehicle-vehicle contacts that began during the step, in time order."""


@contextlib.contextmanager
def _quiet_stdout():
    """Silence C-level stdout (PyBullet's URDF importer prints merge messages)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stdout.flush()
    _c_fflush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "wb") as devnull:
            os.dup2(devnull.fileno(), fd)
            yield
            _c_fflush()  # C stdio buffers when piped: drain it while still redirected
    finally:
        os.dup2(saved, fd)
        os.close(saved)


def _c_fflush() -> None:
    with contextlib.suppress(Exception):
        ctypes.CDLL(None).fflush(None)


def _as_rows(value, rows: int, cols: int, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if cols == 0:
        if arr.shape != (rows,):
            raise ValueError(f"{name} must have shape ({rows},), got {arr.shape}")
    elif arr.shape != (rows, cols):
        raise ValueError(f"{name} must have shape ({rows}, {cols}), got {arr.shape}")
    return arr


class FleetWorld:
    """``N`` Crazyflie 2.x vehicles with their low-level controllers in PyBullet (DIRECT).

    Parameters
    ----------
    initial_positions : (N, 3) array
        Spawn positions of the centres of mass [m, ENU]. Vehicles spawn level; two whose
        collision cylinders overlap raise ``ValueError`` naming both.
    vehicle_ids : (N,) ints, optional
        Ids used in messages and events (default ``0..N-1``); unique.
    initial_yaws : (N,) array, optional
        Spawn yaw [rad] (default 0).
    config : SimConfig, optional
        Rates, force model, ground plane, aerodynamic effects.
    params : CrazyflieParams, optional
        Vehicle figures; its mass and inertia replace the URDF's (the collision body stays).
    gains : ControllerGains, optional
        Low-level controller gains.
    start_time_s : float
        Simulated time of the initial state [s].
    urdf : str or Path, optional
        Vehicle URDF (default: the shipped ``cf2x.urdf``).

    Notes
    -----
    Until the first :meth:`set_setpoints`, each vehicle holds its spawn position and yaw.
    """

    def __init__(
        self,
        initial_positions,
        *,
        vehicle_ids=None,
        initial_yaws=None,
        config: SimConfig | None = None,
        params: CrazyflieParams | None = None,
        gains: ControllerGains | None = None,
        start_time_s: float = 0.0,
        urdf: str | Path | None = None,
    ) -> None:
        self.config = config if config is not None else SimConfig()
        self.params = params if params is not None else CrazyflieParams()
        pos0 = np.asarray(initial_positions, dtype=float)
        if pos0.ndim != 2 or pos0.shape[1] != 3 or pos0.shape[0] < 1:
            raise ValueError(f"initial_positions must have shape (N, 3), got {pos0.shape}")
        if not np.all(np.isfinite(pos0)):
            raise ValueError(f"initial_positions must be finite, got {pos0.tolist()!r}")
        n = pos0.shape[0]
        self.n_vehicles = n
        ids = np.arange(n) if vehicle_ids is None else np.asarray(vehicle_ids)
        if ids.shape != (n,) or not np.issubdtype(ids.dtype, np.integer):
            raise ValueError(f"vehicle_ids must be {n} integers, got {vehicle_ids!r}")
        if len(set(ids.tolist())) != n:
            raise ValueError(f"vehicle_ids must be unique, got {ids.tolist()!r}")
        self.vehicle_ids: tuple[int, ...] = tuple(int(i) for i in ids)
        self._index = {vid: k for k, vid in enumerate(self.vehicle_ids)}
        yaw0 = np.zeros(n) if initial_yaws is None else np.asarray(initial_yaws, dtype=float)
        if yaw0.shape != (n,) or not np.all(np.isfinite(yaw0)):
            raise ValueError(f"initial_yaws must be {n} finite angles [rad], got {initial_yaws!r}")
        if not np.isfinite(start_time_s):
            raise ValueError(f"start_time_s must be finite, got {start_time_s!r}")
        self._check_spawn(pos0)

        cfg = self.config
        self._t0 = float(start_time_s)
        self._k = 0  # physics steps taken; time = t0 + k * dt (no accumulated rounding)
        self._dt = cfg.physics_dt
        self._spc = cfg.steps_per_control
        self._effects_on = cfg.effects.any
        self._per_rotor = cfg.force_model is ForceModel.PER_ROTOR
        self.controller = CascadedController(n, self.params, gains, cfg.gravity)
        self.mixer = Mixer(self.params, cfg.gravity)
        self._ge_clip = ground_effect_clip_height(self.params, self.mixer.max_rpm)

        self._cid = p.connect(p.DIRECT)
        cid = self._cid
        if cid < 0:
            raise RuntimeError("could not start a PyBullet DIRECT physics client")
        try:
            p.resetSimulation(physicsClientId=cid)
            p.setGravity(0.0, 0.0, -cfg.gravity, physicsClientId=cid)
            p.setTimeStep(self._dt, physicsClientId=cid)
            if cfg.ground_plane:
                plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
                self._plane = p.createMultiBody(0.0, plane, physicsClientId=cid)
            path = str(urdf) if urdf is not None else str(urdf_path())
            q0 = yaw_to_quat(yaw0)
            flags = p.URDF_USE_INERTIA_FROM_FILE | p.URDF_MERGE_FIXED_LINKS
            bodies = []
            with _quiet_stdout():
                for k in range(n):
                    bodies.append(
                        p.loadURDF(
                            path,
                            pos0[k].tolist(),
                            q0[k].tolist(),
                            flags=flags,
                            physicsClientId=cid,
                        )
                    )
            inertia = [self.params.ixx, self.params.iyy, self.params.izz]
            for b in bodies:
                # Bullet damps velocities by default; drag is modelled explicitly instead.
                # Mass and inertia come from params (the shipped URDF holds the same).
                p.changeDynamics(
                    b,
                    -1,
                    mass=self.params.mass,
                    localInertiaDiagonal=inertia,
                    linearDamping=0.0,
                    angularDamping=0.0,
                    physicsClientId=cid,
                )
        except Exception:
            p.disconnect(physicsClientId=cid)
            raise
        self._bodies = tuple(bodies)

        # Held setpoints: spawn position, at rest, spawn yaw.
        self._sp_pos = pos0.copy()
        self._sp_vel = np.zeros((n, 3))
        self._sp_acc = np.zeros((n, 3))
        self._sp_jerk = np.zeros((n, 3))
        self._sp_yaw = yaw0.copy()
        self._sp_time = np.full(n, self._t0)  # when each held setpoint arrived [s]
        self._all = np.arange(n)
        self._all.setflags(write=False)
        self._direct = np.zeros(n, dtype=bool)  # vehicles flown by set_motor_speeds
        self._direct_rpm = np.zeros((n, 4))
        self._rpm = np.zeros((n, 4))
        self._rejections = np.zeros(n, dtype=np.int64)
        self._trajectories: list[ZohTrajectory | None] = [None] * n
        self._following = np.zeros(n, dtype=bool)
        lead = self.config.lateral_lead_s
        gains = self.controller.gains
        self._lead_s = (
            float(gains.k_rate[0] / gains.k_attitude[0]) if lead is None else float(lead)
        )

        self._rotor_pos = [r.tolist() for r in self.params.rotor_positions]
        # (4, 3) maps: rotor thrusts [N] -> body torque r_i x (0, 0, f_i), and squared
        # speeds [rpm^2] -> reaction torque (0, 0, s_i km w_i^2).
        r = self.params.rotor_positions
        self._moment_map = np.column_stack([r[:, 1], -r[:, 0], np.zeros(4)])
        self._yaw_map = np.zeros((4, 3))
        self._yaw_map[:, 2] = self.params.km * self.params.yaw_signs
        self._force_lists: list = []
        self._torque_lists: list = []
        self._extra_lists: list = [None] * n
        self._candidates: list[tuple[int, int]] = []
        self._in_contact: set[tuple[int, int]] = set()
        self._events: list[CollisionEvent] = []
        self._radius_bound = float(
            np.hypot(self.params.collision_radius, 0.5 * self.params.collision_height)
        )
        self._read_states()

    # ------------------------------------------------------------------ construction
    def _check_spawn(self, pos: np.ndarray) -> None:
        prm = self.params
        if self.config.ground_plane:
            low = np.flatnonzero(pos[:, 2] < 0.5 * prm.collision_height - 1e-9)
            if low.size:
                k = int(low[0])
                raise ValueError(
                    f"initial_positions: vehicle {self.vehicle_ids[k]} at {pos[k].tolist()} "
                    f"is below the ground (z must be >= {0.5 * prm.collision_height} m)"
                )
        # Upright cylinders overlap when both their horizontal and vertical gaps do.
        dxy = np.hypot(pos[:, None, 0] - pos[None, :, 0], pos[:, None, 1] - pos[None, :, 1])
        dz = np.abs(pos[:, None, 2] - pos[None, :, 2])
        overlap = np.triu((dxy < 2.0 * prm.collision_radius) & (dz < prm.collision_height), 1)
        if overlap.any():
            a, b = (int(v) for v in np.argwhere(overlap)[0])
            raise ValueError(
                f"initial_positions: vehicle {self.vehicle_ids[a]} at {pos[a].tolist()} "
                f"overlaps vehicle {self.vehicle_ids[b]} at {pos[b].tolist()}"
            )

    def close(self) -> None:
        """Disconnect from PyBullet (idempotent)."""
        if getattr(self, "_cid", None) is not None:
            with contextlib.suppress(Exception):
                p.disconnect(physicsClientId=self._cid)
            self._cid = None

    def __del__(self) -> None:
        """Release the PyBullet client if the world was not closed."""
        try:
            self.close()
        except Exception:  # noqa: BLE001 -- interpreter shutdown: modules may be gone
            pass

    def __enter__(self) -> FleetWorld:
        """Enter a ``with`` block; the world closes on exit."""
        return self

    def __exit__(self, *exc) -> None:
        """Close the world."""
        self.close()

    # ------------------------------------------------------------------ properties
    @property
    def time_s(self) -> float:
        """Simulated time [s]."""
        return self._t0 + self._k * self._dt

    @property
    def physics_dt(self) -> float:
        """Physics step [s]."""
        return self._dt

    @property
    def control_dt(self) -> float:
        """Control period [s]."""
        return self.config.control_dt

    @property
    def client_id(self) -> int:
        """PyBullet physics client id of this world."""
        return self._cid

    @property
    def body_ids(self) -> tuple[int, ...]:
        """PyBullet body id of each vehicle, in array order."""
        return self._bodies

    def index_of(self, vehicle_id: int) -> int:
        """Array index of a vehicle id (``ValueError`` if unknown)."""
        try:
            return self._index[int(vehicle_id)]
        except KeyError:
            raise ValueError(f"vehicle_id {vehicle_id!r} is not in this world") from None

    @property
    def positions(self) -> np.ndarray:
        """(N, 3) positions [m, ENU]."""
        self._ensure_fresh()
        return self._pos.copy()

    @property
    def velocities(self) -> np.ndarray:
        """(N, 3) velocities [m/s, world frame]."""
        self._ensure_fresh()
        return self._vel.copy()

    @property
    def quaternions_xyzw(self) -> np.ndarray:
        """(N, 4) attitude quaternions (x, y, z, w), body to world."""
        self._ensure_fresh()
        return self._quat.copy()

    @property
    def body_rates(self) -> np.ndarray:
        """(N, 3) angular velocities [rad/s, body frame]."""
        self._ensure_fresh()
        return self._omega_body.copy()

    @property
    def motor_rpm(self) -> np.ndarray:
        """(N, 4) motor speeds applied in the last physics step [rpm]."""
        return self._rpm.copy()

    @property
    def setpoints(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Held setpoints (copies).

        Returns
        -------
        positions (N, 3) [m], velocities (N, 3) [m/s], accelerations (N, 3) [m/s^2],
        yaws (N,) [rad].
        """
        return self._sp_pos.copy(), self._sp_vel.copy(), self._sp_acc.copy(), self._sp_yaw.copy()

    @property
    def setpoint_jerks(self) -> np.ndarray:
        """(N, 3) held jerk feed-forward [m/s^3] (given or estimated; a copy)."""
        return self._sp_jerk.copy()

    @property
    def following(self) -> np.ndarray:
        """(N,) bool: vehicles flying a trajectory (:meth:`set_trajectory`; a copy)."""
        return self._following.copy()

    @property
    def lateral_lead_s(self) -> float:
        """Horizontal acceleration preview of a followed trajectory [s] (resolved config)."""
        return self._lead_s

    @property
    def rejected_counts(self) -> np.ndarray:
        """(N,) number of setpoints rejected (non-finite) per vehicle so far."""
        return self._rejections.copy()

    @property
    def collisions(self) -> tuple[CollisionEvent, ...]:
        """Every vehicle-vehicle contact onset since the world was built."""
        return tuple(self._events)

    def state(self) -> FleetState:
        """Snapshot of all vehicles now."""
        self._ensure_fresh()
        return FleetState(
            time_s=self.time_s,
            positions=self._pos,
            velocities=self._vel,
            quaternions_xyzw=self._quat,
            body_rates=self._omega_body,
            motor_rpm=self._rpm,
        )

    # ------------------------------------------------------------------ commands
    def _indices(self, vehicles) -> np.ndarray:
        if vehicles is None:
            return self._all
        idx = np.atleast_1d(np.asarray(vehicles))
        if (
            idx.ndim != 1
            or not np.issubdtype(idx.dtype, np.integer)
            or np.any((idx < 0) | (idx >= self.n_vehicles))
            or len(set(idx.tolist())) != idx.size
        ):
            raise ValueError(
                f"vehicles must be unique indices in [0, {self.n_vehicles}), got {vehicles!r}"
            )
        return idx

    def set_setpoints(
        self,
        positions,
        velocities=None,
        accelerations=None,
        yaws=None,
        vehicles=None,
        jerks=None,
    ) -> np.ndarray:
        """Hand new setpoints to the low-level controllers.

        A vehicle whose row holds a NaN or an infinity anywhere is rejected: it keeps its
        previous setpoint (or its motor command, if flown by :meth:`set_motor_speeds`).

        Parameters
        ----------
        positions : (K, 3) array
            Position setpoints [m, ENU]; ``K = N`` or ``len(vehicles)``.
        velocities : (K, 3) array, optional
            Velocity setpoints [m/s] (default zero).
        accelerations : (K, 3) array, optional
            Acceleration feed-forward [m/s^2] (default zero).
        yaws : (K,) array, optional
            Yaw setpoints [rad] (default: keep the held yaw).
        vehicles : (K,) ints, optional
            Array indices (not ids) the rows are for (default all, in order).
        jerks : (K, 3) array, optional
            Jerk feed-forward [m/s^3] (not in the onboard stack's setpoint message).
            Default: zero, or estimated from consecutive accelerations when
            ``SimConfig.estimate_jerk`` is on.

        Returns
        -------
        (K,) bool array: True where the row was rejected.

        Raises
        ------
        ValueError
            On wrong shapes or bad indices (a caller's bug, unlike a NaN in a message).
        """
        idx = self._indices(vehicles)
        k = idx.size
        rows = np.empty((k, 13))  # [p, v, a, yaw, j] per vehicle; one finiteness test
        rows[:, 0:3] = _as_rows(positions, k, 3, "positions")
        rows[:, 3:6] = 0.0 if velocities is None else _as_rows(velocities, k, 3, "velocities")
        rows[:, 6:9] = (
            0.0 if accelerations is None else _as_rows(accelerations, k, 3, "accelerations")
        )
        rows[:, 9] = self._sp_yaw[idx] if yaws is None else _as_rows(yaws, k, 0, "yaws")
        if jerks is not None:
            rows[:, 10:13] = _as_rows(jerks, k, 3, "jerks")
        elif self.config.estimate_jerk:
            # Backward difference of the accelerations of consecutive setpoints; none
            # across a gap longer than the extrapolation horizon (a stream restart).
            gap = (self.time_s - self._sp_time[idx])[:, None]
            fresh = (gap > 0.0) & (gap <= self.config.extrapolation_horizon_s)
            rows[:, 10:13] = np.where(
                fresh, (rows[:, 6:9] - self._sp_acc[idx]) / np.where(fresh, gap, 1.0), 0.0
            )
            same_time = gap[:, 0] <= 0.0  # a re-send at the same instant keeps the estimate
            rows[same_time, 10:13] = self._sp_jerk[idx[same_time]]
        else:
            rows[:, 10:13] = 0.0
        good = np.isfinite(rows).all(axis=1)
        self._rejections[idx] += ~good
        ok = idx if good.all() else idx[good]
        rows = rows[good] if ok is not idx else rows
        self._sp_pos[ok] = rows[:, 0:3]
        self._sp_vel[ok] = rows[:, 3:6]
        self._sp_acc[ok] = rows[:, 6:9]
        self._sp_jerk[ok] = rows[:, 10:13]
        self._sp_yaw[ok] = rows[:, 9]
        self._sp_time[ok] = self.time_s
        self._stop_following(ok)
        if self._direct.any():
            released = ok[self._direct[ok]]
            if released.size:  # back under the controller: start its integrator afresh
                self._direct[released] = False
                self.controller.reset(released)
        return ~good

    def set_motor_speeds(self, rpm, vehicles=None) -> None:
        """Fly vehicles open loop at fixed motor speeds until their next setpoint.

        The speeds take effect at the next control tick (as a controller output would).

        Parameters
        ----------
        rpm : (K, 4) array
            Motor speeds [rpm] within ``[min_rpm, max_rpm]``.
        vehicles : (K,) ints, optional
            Array indices the rows are for (default all).
        """
        idx = self._indices(vehicles)
        w = _as_rows(rpm, idx.size, 4, "rpm")
        lo, hi = self.mixer.min_rpm, self.mixer.max_rpm
        if not np.all(np.isfinite(w)) or np.any((w < lo) | (w > hi)):
            raise ValueError(f"rpm must be finite and within [{lo}, {hi}], got {w.tolist()!r}")
        self._direct[idx] = True
        self._direct_rpm[idx] = w
        self._stop_following(idx)

    def set_trajectory(self, vehicle: int, trajectory: ZohTrajectory | None) -> None:
        """Fly a vehicle along a trajectory until its next setpoint or motor command.

        None stops following: the vehicle holds the trajectory's setpoint of now.

        Every control tick takes the position, velocity and vertical acceleration of
        ``trajectory`` at that tick, and its horizontal acceleration
        ``SimConfig.lateral_lead_s`` later (:attr:`lateral_lead_s`).

        Parameters
        ----------
        vehicle : int
            Array index (not id).
        trajectory : ZohTrajectory or None
        """
        (k,) = self._indices([vehicle]).tolist()
        if trajectory is not None and not isinstance(trajectory, ZohTrajectory):
            raise ValueError(f"trajectory must be a ZohTrajectory or None, got {trajectory!r}")
        if trajectory is None:
            held = self._trajectories[k]
            if held is not None:
                p_sp, v_sp, a_sp = held.sample(self.time_s)
                self.set_setpoints(p_sp[None], v_sp[None], a_sp[None], vehicles=[k])
            return
        if self._direct[k]:
            self._direct[k] = False
            self.controller.reset([k])
        self._trajectories[k] = trajectory
        self._following[k] = True

    def _stop_following(self, idx: np.ndarray) -> None:
        if self._following[idx].any():
            self._following[idx] = False
            for k in idx.tolist():
                self._trajectories[k] = None

    def reset_state(
        self, vehicles, positions, quaternions_xyzw=None, velocities=None, body_rates=None
    ) -> None:
        """Place vehicles in a given state (tests, scenario resets); setpoints are unchanged.

        Parameters
        ----------
        vehicles : (K,) ints
            Array indices.
        positions : (K, 3) array
            Positions [m, ENU].
        quaternions_xyzw : (K, 4) array, optional
            Attitudes, body to world (default level, yaw 0); normalised here.
        velocities : (K, 3) array, optional
            Velocities [m/s, world frame] (default zero).
        body_rates : (K, 3) array, optional
            Angular velocities [rad/s, body frame] (default zero).
        """
        idx = self._indices(vehicles)
        k = idx.size
        pos = _as_rows(positions, k, 3, "positions")
        quat = (
            np.tile([0.0, 0.0, 0.0, 1.0], (k, 1))
            if quaternions_xyzw is None
            else _as_rows(quaternions_xyzw, k, 4, "quaternions_xyzw")
        )
        vel = np.zeros((k, 3)) if velocities is None else _as_rows(velocities, k, 3, "velocities")
        rates = (
            np.zeros((k, 3)) if body_rates is None else _as_rows(body_rates, k, 3, "body_rates")
        )
        norms = np.linalg.norm(quat, axis=1)
        for name, arr in (("positions", pos), ("velocities", vel), ("body_rates", rates)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} must be finite, got {arr.tolist()!r}")
        if not np.all(np.isfinite(norms)) or np.any(norms < 1e-9):
            raise ValueError(
                f"quaternions_xyzw must be finite and non-zero, got {quat.tolist()!r}"
            )
        quat = quat / norms[:, None]
        omega_world = np.einsum("nij,nj->ni", quat_to_matrix(quat), rates)
        cid = self._cid
        for j, i in enumerate(idx.tolist()):
            b = self._bodies[i]
            p.resetBasePositionAndOrientation(
                b, pos[j].tolist(), quat[j].tolist(), physicsClientId=cid
            )
            p.resetBaseVelocity(b, vel[j].tolist(), omega_world[j].tolist(), physicsClientId=cid)
        self._read_states()
        self._update_candidates()

    # ------------------------------------------------------------------ stepping
    def step(self, duration_s: float | None = None) -> StepResult:
        """Advance the simulation.

        Parameters
        ----------
        duration_s : float, optional
            Simulated time to advance [s]: a positive multiple of the physics step
            (default one control period). The controller ticks on its own clock
            (every ``physics_hz / control_hz`` physics steps since the start), so any
            duration keeps the control rate exact.

        Returns
        -------
        StepResult with the final time and the collisions that began meanwhile.
        """
        if duration_s is None:
            n_steps = self._spc
        else:
            steps = float(duration_s) / self._dt
            n_steps = int(round(steps))
            if not np.isfinite(steps) or n_steps < 1 or abs(steps - n_steps) > 1e-6:
                raise ValueError(
                    f"duration_s must be a positive multiple of the physics step "
                    f"{self._dt!r} s, got {duration_s!r}"
                )
        first_event = len(self._events)
        for _ in range(n_steps):
            self._physics_step()
        return StepResult(self.time_s, tuple(self._events[first_event:]))

    def _physics_step(self) -> None:
        if self._k % self._spc == 0:
            self._control_tick()
        if self._effects_on:
            self._ensure_fresh()
            self._build_force_lists(with_effects=True)
        cid = self._cid
        aef, aet, lf = p.applyExternalForce, p.applyExternalTorque, p.LINK_FRAME
        # Positional arguments, the last one physicsClientId: keywords cost ~2x per call,
        # and these calls are most of the time per step.
        if self._per_rotor:
            r0, r1, r2, r3 = self._rotor_pos
            for b, (f0, f1, f2, f3), extra, torque in zip(
                self._bodies, self._force_lists, self._extra_lists, self._torque_lists
            ):
                aef(b, -1, f0, r0, lf, cid)
                aef(b, -1, f1, r1, lf, cid)
                aef(b, -1, f2, r2, lf, cid)
                aef(b, -1, f3, r3, lf, cid)
                if extra is not None:
                    aef(b, -1, extra, _ZERO3, lf, cid)
                aet(b, -1, torque, lf, cid)
        else:
            for b, f, torque in zip(self._bodies, self._force_lists, self._torque_lists):
                aef(b, -1, f, _ZERO3, lf, cid)
                aet(b, -1, torque, lf, cid)
        p.stepSimulation(cid)
        self._k += 1
        self._fresh = False
        if self._candidates:
            self._check_contacts()

    def _control_tick(self) -> None:
        self._ensure_fresh()
        sp_pos, sp_vel, sp_acc = self._sp_pos, self._sp_vel, self._sp_acc
        sp_jerk = self._sp_jerk if self._sp_jerk.any() else None
        if self.config.setpoint_hold is SetpointHold.EXTRAPOLATE:
            age = self.time_s - self._sp_time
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
        if self._following.any():
            sp_pos, sp_vel, sp_acc = sp_pos.copy(), sp_vel.copy(), sp_acc.copy()
            if sp_jerk is not None:
                sp_jerk = sp_jerk.copy()
            t = self.time_s
            for k in np.flatnonzero(self._following).tolist():
                traj = self._trajectories[k]
                sp_pos[k], sp_vel[k], sp_acc[k] = traj.sample(t)
                sp_acc[k, :2] = traj.acceleration(t + self._lead_s)[:2]
                if sp_jerk is not None:
                    sp_jerk[k] = 0.0
        rpm = self.controller.compute(
            self._pos,
            self._vel,
            self._rot,
            self._omega_body,
            sp_pos,
            sp_vel,
            sp_acc,
            self._sp_yaw,
            self.config.control_dt,
            sp_jerk,
        )
        if self._direct.any():
            rpm[self._direct] = self._direct_rpm[self._direct]
        self._rpm = rpm
        if not self._effects_on:
            self._build_force_lists(with_effects=False)
        self._update_candidates()

    def _build_force_lists(self, with_effects: bool) -> None:
        """Body-frame forces and torques per vehicle, as Python lists for PyBullet."""
        rpm = self._rpm
        prm = self.params
        w2 = rpm * rpm
        rotor_thrust = prm.kf * w2  # (N, 4) [N]
        body_force = None
        if with_effects:
            fx = self.config.effects
            body_force = np.zeros((self.n_vehicles, 3))
            if fx.ground_effect:
                rotor_thrust = rotor_thrust + ground_effect_thrust(
                    rpm, self._pos, self._rot, prm, self._ge_clip
                )
            if fx.drag:
                body_force += drag_force_body(rpm, self._vel, self._rot, prm)
            if fx.downwash:
                dw = downwash_force_world(self._pos, prm)
                body_force += np.einsum("nji,nj->ni", self._rot, dw)
        yaw_torque = w2 @ self._yaw_map  # (N, 3) [N m], reaction torques about body z
        if self._per_rotor:
            forces = np.zeros((self.n_vehicles, 4, 3))
            forces[:, :, 2] = rotor_thrust
            self._force_lists = forces.tolist()
            self._torque_lists = yaw_torque.tolist()
            self._extra_lists = (
                [None] * self.n_vehicles if body_force is None else body_force.tolist()
            )
        else:
            force = np.zeros((self.n_vehicles, 3))
            force[:, 2] = rotor_thrust.sum(axis=1)
            if body_force is not None:
                force += body_force
            # Moments of the rotor thrusts about the centre of mass, r_i x (0, 0, f_i).
            self._force_lists = force.tolist()
            self._torque_lists = (rotor_thrust @ self._moment_map + yaw_torque).tolist()

    # ------------------------------------------------------------------ state
    def _ensure_fresh(self) -> None:
        if not self._fresh:
            self._read_states()

    def _read_states(self) -> None:
        cid = self._cid
        get_pose, get_vel = p.getBasePositionAndOrientation, p.getBaseVelocity
        poses = [get_pose(b, cid) for b in self._bodies]
        vels = [get_vel(b, cid) for b in self._bodies]
        self._pos = np.array([q[0] for q in poses])
        self._quat = np.array([q[1] for q in poses])
        self._vel = np.array([v[0] for v in vels])
        omega_world = np.array([v[1] for v in vels])
        self._rot = quat_to_matrix(self._quat)
        self._omega_body = np.einsum("nji,nj->ni", self._rot, omega_world)
        self._fresh = True

    @property
    def yaws(self) -> np.ndarray:
        """(N,) yaw angles [rad] (ZYX Euler)."""
        self._ensure_fresh()
        return yaw_of_matrix(self._rot)

    # ------------------------------------------------------------------ collisions
    def _update_candidates(self) -> None:
        """Find the pairs that could touch before the next control tick.

        Contacts are queried only for them: a few PyBullet calls per step instead of
        fetching every contact (ground contacts included) each step.
        """
        if self.n_vehicles < 2:
            return
        pos, vel = self._pos, self._vel
        diff = pos[:, None, :] - pos[None, :, :]
        dist = np.sqrt(np.einsum("abi,abi->ab", diff, diff))
        speed = np.sqrt(np.einsum("ni,ni->n", vel, vel))
        # Reach within a control period, doubled, plus a margin for accelerations.
        reach = (2.0 * self.config.control_dt) * (speed[:, None] + speed[None, :])
        near = np.triu(dist < reach + (2.0 * self._radius_bound + 0.05), 1)
        a_idx, b_idx = np.nonzero(near)
        pairs = set(zip(a_idx.tolist(), b_idx.tolist()))
        self._candidates = sorted(pairs | self._in_contact)
        self._in_contact &= pairs

    def _check_contacts(self) -> None:
        cid = self._cid
        bodies = self._bodies
        for a, b in self._candidates:
            points = p.getContactPoints(bodies[a], bodies[b], physicsClientId=cid)
            touching = [c for c in points if c[8] <= 0.0]
            if not touching:
                self._in_contact.discard((a, b))
                continue
            if (a, b) in self._in_contact:
                continue
            self._in_contact.add((a, b))
            deepest = min(touching, key=lambda c: c[8])
            pa = p.getBasePositionAndOrientation(bodies[a], physicsClientId=cid)[0]
            pb = p.getBasePositionAndOrientation(bodies[b], physicsClientId=cid)[0]
            self._events.append(
                CollisionEvent(
                    time_s=self.time_s,
                    vehicle_a=self.vehicle_ids[a],
                    vehicle_b=self.vehicle_ids[b],
                    index_a=a,
                    index_b=b,
                    position_a=np.array(pa),
                    position_b=np.array(pb),
                    contact_point=np.array(deepest[5]),
                    penetration=float(-deepest[8]),
                )
            )
