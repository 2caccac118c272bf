"""A fleet of simulated Crazyflie 2.x vehicles in one headless PyBullet world.

Typical use by a simulator node (simulated time only; nothing here reads a wall clock)::

    world = FleetWorld(initial_positions, vehicle_ids=[1, 2, 3])
    while running:
        rejected = world.set_setpoints(p_sp, v_sp, a_sp)   # (N,) bool, NaN rows kept out
        result = world.step(0.1)                            # advance 0.1 s of sim time
        state = world.state()                               # FleetState, arrays (N, ...)
        for event in result.collisions: ...                 # vehicle-vehicle contacts

Per physics step the world applies the rotor forces of every vehicle
(:mod:`l2f_sim.rotor_forces`: held in the body frame over a control period, re-applied
each step because PyBullet clears external forces after a step), steps PyBullet and
checks contacts of the vehicle pairs that are close enough to touch
(:mod:`l2f_sim.contacts`). Per control tick it reads all states and runs the vectorised
:class:`l2f_sim.controller.CascadedController` on the setpoints it holds
(:mod:`l2f_sim.setpoints`). The PyBullet client and its bodies are set up by
:mod:`l2f_sim.pybullet_client`.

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
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as p

from .config import SimConfig
from .contacts import ContactMonitor
from .controller import CascadedController, ControllerGains
from .mixer import Mixer
from .params import CrazyflieParams
from .pybullet_client import open_client, read_body_states
from .rotations import quat_to_matrix, yaw_of_matrix
from .rotor_forces import RotorForces
from .setpoints import HeldSetpoints, as_rows
from .state import CollisionEvent, FleetState
from .trajectory import ZohTrajectory


@dataclass(frozen=True)
class StepResult:
    """Outcome of :meth:`FleetWorld.step`."""

    time_s: float
    """Simulated time at the end of the step [s]."""
    collisions: tuple[CollisionEvent, ...]
    """Vehicle-vehicle contacts that began during the step, in time order."""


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
        self.controller = CascadedController(n, self.params, gains, cfg.gravity)
        self.mixer = Mixer(self.params, cfg.gravity)
        self._cid, self._bodies = open_client(cfg, self.params, pos0, yaw0, urdf)

        lead = cfg.lateral_lead_s
        gains = self.controller.gains
        lead_s = float(gains.k_rate[0] / gains.k_attitude[0]) if lead is None else float(lead)
        # Held setpoints: spawn position, at rest, spawn yaw.
        self._setpoints = HeldSetpoints(pos0, yaw0, self._t0, cfg, lead_s)
        self._all = np.arange(n)
        self._all.setflags(write=False)
        self._direct = np.zeros(n, dtype=bool)  # vehicles flown by set_motor_speeds
        self._direct_rpm = np.zeros((n, 4))
        self._rpm = np.zeros((n, 4))
        self._forces = RotorForces(n, self.params, cfg, self.mixer.max_rpm)
        self._contacts = ContactMonitor(self.vehicle_ids, self.params, cfg.control_dt)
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
        sp = self._setpoints
        return sp.pos.copy(), sp.vel.copy(), sp.acc.copy(), sp.yaw.copy()

    @property
    def setpoint_jerks(self) -> np.ndarray:
        """(N, 3) held jerk feed-forward [m/s^3] (given or estimated; a copy)."""
        return self._setpoints.jerk.copy()

    @property
    def following(self) -> np.ndarray:
        """(N,) bool: vehicles flying a trajectory (:meth:`set_trajectory`; a copy)."""
        return self._setpoints.following.copy()

    @property
    def lateral_lead_s(self) -> float:
        """Horizontal acceleration preview of a followed trajectory [s] (resolved config)."""
        return self._setpoints.lead_s

    @property
    def rejected_counts(self) -> np.ndarray:
        """(N,) number of setpoints rejected (non-finite) per vehicle so far."""
        return self._setpoints.rejections.copy()

    @property
    def collisions(self) -> tuple[CollisionEvent, ...]:
        """Every vehicle-vehicle contact onset since the world was built."""
        return tuple(self._contacts.events)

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
        good, ok = self._setpoints.accept(
            idx, self.time_s, positions, velocities, accelerations, yaws, jerks
        )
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
        w = as_rows(rpm, idx.size, 4, "rpm")
        lo, hi = self.mixer.min_rpm, self.mixer.max_rpm
        if not np.all(np.isfinite(w)) or np.any((w < lo) | (w > hi)):
            raise ValueError(f"rpm must be finite and within [{lo}, {hi}], got {w.tolist()!r}")
        self._direct[idx] = True
        self._direct_rpm[idx] = w
        self._setpoints.stop_following(idx)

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
            held = self._setpoints.trajectories[k]
            if held is not None:
                p_sp, v_sp, a_sp = held.sample(self.time_s)
                self.set_setpoints(p_sp[None], v_sp[None], a_sp[None], vehicles=[k])
            return
        if self._direct[k]:
            self._direct[k] = False
            self.controller.reset([k])
        self._setpoints.follow(k, trajectory)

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
        pos = as_rows(positions, k, 3, "positions")
        quat = (
            np.tile([0.0, 0.0, 0.0, 1.0], (k, 1))
            if quaternions_xyzw is None
            else as_rows(quaternions_xyzw, k, 4, "quaternions_xyzw")
        )
        vel = np.zeros((k, 3)) if velocities is None else as_rows(velocities, k, 3, "velocities")
        rates = np.zeros((k, 3)) if body_rates is None else as_rows(body_rates, k, 3, "body_rates")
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
        self._contacts.update_candidates(self._pos, self._vel)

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
        events = self._contacts.events
        first_event = len(events)
        for _ in range(n_steps):
            self._physics_step()
        return StepResult(self.time_s, tuple(events[first_event:]))

    def _physics_step(self) -> None:
        if self._k % self._spc == 0:
            self._control_tick()
        if self._effects_on:
            self._ensure_fresh()
            self._forces.build(self._rpm, self._pos, self._vel, self._rot, with_effects=True)
        cid = self._cid
        self._forces.apply(cid, self._bodies)
        p.stepSimulation(cid)
        self._k += 1
        self._fresh = False
        if self._contacts.candidates:
            self._contacts.check(cid, self._bodies, self.time_s)

    def _control_tick(self) -> None:
        self._ensure_fresh()
        sp_pos, sp_vel, sp_acc, sp_jerk = self._setpoints.commanded(self.time_s)
        rpm = self.controller.compute(
            self._pos,
            self._vel,
            self._rot,
            self._omega_body,
            sp_pos,
            sp_vel,
            sp_acc,
            self._setpoints.yaw,
            self.config.control_dt,
            sp_jerk,
        )
        if self._direct.any():
            rpm[self._direct] = self._direct_rpm[self._direct]
        self._rpm = rpm
        if not self._effects_on:
            self._forces.build(rpm, self._pos, self._vel, self._rot, with_effects=False)
        self._contacts.update_candidates(self._pos, self._vel)

    # ------------------------------------------------------------------ state
    def _ensure_fresh(self) -> None:
        if not self._fresh:
            self._read_states()

    def _read_states(self) -> None:
        self._pos, self._quat, self._vel, omega_world = read_body_states(self._cid, self._bodies)
        self._rot = quat_to_matrix(self._quat)
        self._omega_body = np.einsum("nji,nj->ni", self._rot, omega_world)
        self._fresh = True

    @property
    def yaws(self) -> np.ndarray:
        """(N,) yaw angles [rad] (ZYX Euler)."""
        self._ensure_fresh()
        return yaw_of_matrix(self._rot)
