"""Vehicle-vehicle contact detection of a :class:`~l2f_sim.world.FleetWorld`.

:class:`ContactMonitor` records a :class:`~l2f_sim.state.CollisionEvent` at the onset of
each contact between two vehicles. At every control tick it picks the pairs that could
touch before the next one (from positions and speeds), and after every physics step it
queries PyBullet's contact points of those pairs only: a few calls per step instead of
fetching every contact (ground contacts included) each step.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from .params import CrazyflieParams
from .state import CollisionEvent


class ContactMonitor:
    """Contact onsets between the vehicles of one world.

    Parameters
    ----------
    vehicle_ids : tuple of int
        Ids in array order (named in the events).
    params : CrazyflieParams
        Collision cylinder of a vehicle.
    control_dt : float
        Control period [s]: how far ahead a candidate pair is looked for.

    Attributes
    ----------
    events : list of CollisionEvent
        Every contact onset so far, in time order.
    """

    def __init__(self, vehicle_ids, params: CrazyflieParams, control_dt: float) -> None:
        self.vehicle_ids = tuple(vehicle_ids)
        self.control_dt = control_dt
        self.candidates: list[tuple[int, int]] = []
        self.events: list[CollisionEvent] = []
        self._in_contact: set[tuple[int, int]] = set()
        self._radius_bound = float(
            np.hypot(params.collision_radius, 0.5 * params.collision_height)
        )

    def update_candidates(self, pos: np.ndarray, vel: np.ndarray) -> None:
        """Find the pairs that could touch before the next control tick.

        ``pos`` (N, 3) [m] and ``vel`` (N, 3) [m/s]: the vehicles' states now. Pairs in
        contact stay candidates until they part.
        """
        if len(self.vehicle_ids) < 2:
            return
        diff = pos[:, None, :] - pos[None, :, :]
        dist = np.sqrt(np.einsum("abi,abi->ab", diff, diff))
        speed = np.sqrt(np.einsum("ni,ni->n", vel, vel))
        # Reach within a control period, doubled, plus a margin for accelerations.
        reach = (2.0 * self.control_dt) * (speed[:, None] + speed[None, :])
        near = np.triu(dist < reach + (2.0 * self._radius_bound + 0.05), 1)
        a_idx, b_idx = np.nonzero(near)
        pairs = set(zip(a_idx.tolist(), b_idx.tolist()))
        self.candidates = sorted(pairs | self._in_contact)
        self._in_contact &= pairs

    def check(self, cid: int, bodies, time_s: float) -> None:
        """Record the contacts among the candidate pairs that began at ``time_s`` [s]."""
        for a, b in self.candidates:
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
            self.events.append(
                CollisionEvent(
                    time_s=time_s,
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
