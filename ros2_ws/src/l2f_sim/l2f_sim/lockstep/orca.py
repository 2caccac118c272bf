"""ORCA-3D (RVO2-3D, PyPI ``jt-pyrvo23d``, module ``rvo23d``) as a lockstep fleet method.

Each UAS broadcasts its state (position, velocity) every cycle; in its own cycle it
builds an RVO2-3D problem of itself and the peers it has heard of within
:data:`NEIGHBOR_DIST_M` (their last states, extrapolated at constant velocity to now),
with its preferred velocity towards its plan's point one cycle ahead (capped at the
speed limit), and takes RVO2-3D's new velocity for itself. That velocity is then brought
within the paper's acceleration limit (per axis, ``|dv| <= 5.9 m/s^2 * 0.1 s``) and speed
limit (``|v_i| <= 2 m/s``) and held as the setpoint until the next cycle (10 Hz).

Radius: ORCA keeps the Euclidean distance of two centres at least ``2 r``, and
``|d|_inf >= |d|_2 / sqrt(3)``, so ``2 r >= sqrt(3) delta`` implies inf-norm separation
``>= delta``; :data:`RADIUS_MARGIN` on top budgets the 10 Hz steps, the acceleration
limit and the tracking lag: ``r = RADIUS_MARGIN * sqrt(3) / 2 * delta``. ORCA knows no
missions: tubes are not among its constraints.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from l2f_deconflict.protocol.fleet_sim import PlanSpec
from l2f_sim.lockstep.methods import Command, Message, PlanTracking
from l2f_sim.lockstep.plans import plan_state

CYCLE_S = 0.1
"""ORCA step: the harness' cycle [s]."""
NEIGHBOR_DIST_M = 3.0
"""Peers within this distance are ORCA neighbours [m]."""
MAX_NEIGHBORS = 12
"""At most this many neighbours per agent."""
TIME_HORIZON_S = 1.5
"""ORCA's time horizon for other agents [s]."""
RADIUS_MARGIN = 1.2
"""Factor over the radius ``sqrt(3) / 2 * delta`` whose clearance implies inf-norm delta."""
SPEED_LIMIT = 2.0
"""Speed limit [m/s]: the paper's ``v_max``, Euclidean in ORCA, per axis after it."""
ACCEL_LIMIT = 5.9
"""Per-axis acceleration limit applied to ORCA's output [m/s^2] (the paper's ``u_max``)."""
STATE_BYTES = 96
"""A state broadcast: header, id, position and velocity as float64 [bytes]."""


def orca_radius(delta: float) -> float:
    """Agent radius [m] whose ORCA clearance implies inf-norm separation >= ``delta``."""
    return RADIUS_MARGIN * np.sqrt(3.0) / 2.0 * float(delta)


class OrcaMethod(PlanTracking):
    """ORCA-3D per UAS (see the module docstring)."""

    name = "orca"

    def start(self, plans: Mapping[int, PlanSpec], delta: float, seed: int) -> None:
        """Plans, the radius and every UAS' held command."""
        import rvo23d  # the optional ORCA-3D library, needed by this method only

        super().start(plans, delta, seed)
        self._rvo = rvo23d
        self.radius = orca_radius(delta)
        self.heard: dict[int, dict[int, tuple[float, np.ndarray]]] = {u: {} for u in plans}
        self.held: dict[int, tuple[float, np.ndarray, np.ndarray]] = {}

    def _neighbours(self, uid: int, now: float, p: np.ndarray) -> list[np.ndarray]:
        out = []
        for t, x in self.heard[uid].values():
            q = x[0:3] + x[3:6] * (now - t)
            if np.linalg.norm(q - p) <= NEIGHBOR_DIST_M:
                out.append(np.concatenate([q, x[3:6]]))
        return out

    def cycle(self, uid, now, inbox, state) -> list[Message]:
        """Read peers' states, one RVO2-3D step, limits, broadcast the own state."""
        for m in inbox:
            if m.kind == "state":
                t, x = m.payload
                self.heard[uid][m.sender] = (t, x)
        x = np.asarray(state, dtype=float)
        p, v = x[0:3], x[3:6]
        target = plan_state(self.plans[uid], now + CYCLE_S)[0][0]
        pref = (target - p) / CYCLE_S
        speed = np.linalg.norm(pref)
        if speed > SPEED_LIMIT:
            pref *= SPEED_LIMIT / speed
        sim = self._rvo.PyRVOSimulator(
            CYCLE_S, NEIGHBOR_DIST_M, MAX_NEIGHBORS, TIME_HORIZON_S, self.radius, SPEED_LIMIT,
            (0.0, 0.0, 0.0),
        )  # fmt: skip
        sim.addAgent(tuple(p))
        sim.setAgentVelocity(0, tuple(v))
        sim.setAgentPrefVelocity(0, tuple(pref))
        for i, q in enumerate(self._neighbours(uid, now, p), start=1):
            sim.addAgent(tuple(q[0:3]))
            sim.setAgentVelocity(i, tuple(q[3:6]))
            sim.setAgentPrefVelocity(i, tuple(q[3:6]))
        sim.doStep()
        new_v = np.array(sim.getAgentVelocity(0), dtype=float)
        dv = np.clip(new_v - v, -ACCEL_LIMIT * CYCLE_S, ACCEL_LIMIT * CYCLE_S)
        command = np.clip(v + dv, -SPEED_LIMIT, SPEED_LIMIT)
        self.held[uid] = (float(now), p.copy(), command)
        return [Message("state", uid, (float(now), x.copy()), STATE_BYTES)]

    def setpoint(self, uid: int, t: float) -> Command:
        """The held velocity from the position at the cycle (the plan before a cycle)."""
        if uid not in self.held:
            return self.plan_command(uid, t)
        t0, p0, v = self.held[uid]
        return Command(p0 + v * (t - t0), v, np.zeros(3))
