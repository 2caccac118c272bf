"""The PyBullet DIRECT client of a :class:`~l2f_sim.world.FleetWorld`: start, bodies, states.

:func:`open_client` starts a headless client with gravity, the time step, the optional
ground plane and one rigid body per vehicle (mass and inertia from
:class:`~l2f_sim.params.CrazyflieParams`, no Bullet damping: drag is modelled
explicitly); :func:`read_body_states` reads every body's pose and velocity in one pass.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from pathlib import Path

import numpy as np
import pybullet as p

from .assets import urdf_path
from .config import SimConfig
from .params import CrazyflieParams
from .rotations import yaw_to_quat


@contextlib.contextmanager
def quiet_stdout():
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


def open_client(
    config: SimConfig,
    params: CrazyflieParams,
    positions: np.ndarray,
    yaws: np.ndarray,
    urdf: str | Path | None = None,
) -> tuple[int, tuple[int, ...]]:
    """Start a DIRECT client holding one body per vehicle.

    Parameters
    ----------
    config : SimConfig
        Gravity, physics step and ground plane.
    params : CrazyflieParams
        Mass and inertia given to every body (they replace the URDF's).
    positions : (N, 3) array
        Spawn positions of the centres of mass [m, ENU].
    yaws : (N,) array
        Spawn yaws [rad]; the bodies spawn level.
    urdf : str or Path, optional
        Vehicle URDF (default: the shipped ``cf2x.urdf``).

    Returns
    -------
    (client id, body id of each vehicle in array order)

    Raises
    ------
    RuntimeError
        When PyBullet cannot start a client; a failure while loading disconnects it.
    """
    cid = p.connect(p.DIRECT)
    if cid < 0:
        raise RuntimeError("could not start a PyBullet DIRECT physics client")
    try:
        p.resetSimulation(physicsClientId=cid)
        p.setGravity(0.0, 0.0, -config.gravity, physicsClientId=cid)
        p.setTimeStep(config.physics_dt, physicsClientId=cid)
        if config.ground_plane:
            plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
            p.createMultiBody(0.0, plane, physicsClientId=cid)
        path = str(urdf) if urdf is not None else str(urdf_path())
        q0 = yaw_to_quat(yaws)
        flags = p.URDF_USE_INERTIA_FROM_FILE | p.URDF_MERGE_FIXED_LINKS
        bodies = []
        with quiet_stdout():
            for k in range(positions.shape[0]):
                bodies.append(
                    p.loadURDF(
                        path,
                        positions[k].tolist(),
                        q0[k].tolist(),
                        flags=flags,
                        physicsClientId=cid,
                    )
                )
        inertia = [params.ixx, params.iyy, params.izz]
        for b in bodies:
            # Bullet damps velocities by default; drag is modelled explicitly instead.
            # Mass and inertia come from params (the shipped URDF holds the same).
            p.changeDynamics(
                b,
                -1,
                mass=params.mass,
                localInertiaDiagonal=inertia,
                linearDamping=0.0,
                angularDamping=0.0,
                physicsClientId=cid,
            )
    except Exception:
        p.disconnect(physicsClientId=cid)
        raise
    return cid, tuple(bodies)


def read_body_states(cid: int, bodies) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every body's state now.

    Returns
    -------
    positions (N, 3) [m], quaternions (N, 4) (x, y, z, w), velocities (N, 3) [m/s] and
    angular velocities (N, 3) [rad/s], all in the world frame.
    """
    get_pose, get_vel = p.getBasePositionAndOrientation, p.getBaseVelocity
    poses = [get_pose(b, cid) for b in bodies]
    vels = [get_vel(b, cid) for b in bodies]
    pos = np.array([q[0] for q in poses])
    quat = np.array([q[1] for q in poses])
    vel = np.array([v[0] for v in vels])
    omega_world = np.array([v[1] for v in vels])
    return pos, quat, vel, omega_world
