"""One UAS of the multi-UAS method (:class:`MultiAgent`): one CA-MPC a cycle, no exchanges.

It offers the look-ahead interface of :class:`~l2f_deconflict.protocol.ProtocolAgent`
(``set_plan``, ``on_odometry``, ``on_lookahead``, ``lookahead``, ``tick``,
``setpoint``, ``conflict_request``), so the in-process fleet and the nodes host either.
Each :meth:`tick`, at grid step k, it revises its intended trajectory from
``k_a = k + lead_steps``:

1. stack the fresh look-aheads of all neighbours on the window and keep those in reach
   (:mod:`~l2f_deconflict.multi.screening`);
2. obstacles: every neighbour of higher rank (:mod:`~l2f_deconflict.multi.priority`)
   over the whole window, and the guard steps of every lower-ranked one;
3. if the intended trajectory is clear of them (:mod:`~l2f_deconflict.multi.check`) it
   is kept; otherwise the CA-MPC against all of them (:mod:`~l2f_deconflict.multi.planner`)
   gives a revision, adopted only if the check passes; else the current trajectory is
   braked along its path to hover (:mod:`~l2f_deconflict.multi.fallback`) when that
   passes the check, or, when nothing does, the attempt that keeps the most distance
   is flown and counted in ``stats["uncleared"]``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from l2f_core.model import DoubleIntegrator
from l2f_deconflict.multi.check import Obstacles, clear, clearance
from l2f_deconflict.multi.config import MultiConfig
from l2f_deconflict.multi.fallback import brake_to_hover
from l2f_deconflict.multi.planner import CyclePlanner, PlanStatus
from l2f_deconflict.multi.priority import outranks
from l2f_deconflict.multi.screening import in_reach
from l2f_deconflict.protocol.agent import ProtocolStats
from l2f_deconflict.protocol.grid import IntendedTrajectory, PlanGrid, grid_index
from l2f_deconflict.protocol.messages import (
    Actions,
    Adoption,
    EventCode,
    Level,
    OutcomeCode,
    ProtocolEvent,
)
from l2f_deconflict.protocol.outputs import IntendedOutputs
from l2f_deconflict.protocol.peers import PeerTracking, peer_window


class MultiAgent(PeerTracking, IntendedOutputs):
    """One UAS' side of the multi-UAS method (see the module docstring).

    Parameters
    ----------
    config : MultiConfig
        Settings.

    Attributes
    ----------
    stats : ProtocolStats
        Counts: ``cycles``, ``lp_solves``, ``kept`` (intended trajectory clear),
        ``adopted``, ``repairs``, ``swaps``, ``tube_exits``, ``fallbacks`` (braked to
        hover), ``uncleared`` (no trajectory passed the check), ``peer_expired``.
    adoptions : list of Adoption
        Every revision adopted (role ``"multi"``; a fallback has outcome ``FAILED``).
    cycle_cpu_s : list of float
        Process time of each :meth:`tick` [s].
    """

    def __init__(self, config: MultiConfig) -> None:
        self.config = config
        self.model = DoubleIntegrator(dt=config.dt, u_max=config.u_max, v_max=config.v_max)
        self.planner = CyclePlanner(config, self.model)
        self.intended: IntendedTrajectory | None = None
        self._peers = {}
        self._sequence = 0
        self._odom: tuple[float, np.ndarray] | None = None
        self.stats = ProtocolStats()
        self.adoptions: list[Adoption] = []
        self.cycle_cpu_s: list[float] = []

    @property
    def uas_id(self) -> int:
        """Id of this UAS."""
        return int(self.config.uas_id)

    @property
    def busy(self) -> bool:
        """Always False: the method holds no exchange open."""
        return False

    @property
    def sequence(self) -> int:
        """Sequence of the latest look-ahead built by :meth:`lookahead`."""
        return self._sequence

    def warm_up(self) -> None:
        """Build and solve the CA-MPC once, before the flight."""
        self.planner.warm_up()

    def set_plan(self, t0: float, dt: float, states: np.ndarray, rho: float) -> Actions:
        """Adopt a mission plan (it replaces the intended trajectory)."""
        self.intended = IntendedTrajectory(PlanGrid(t0, dt, states, rho, self.config.dt))
        self.stats.counts[EventCode.PLAN_RECEIVED.value] += 1
        return Actions(
            events=(
                ProtocolEvent(
                    EventCode.PLAN_RECEIVED,
                    Level.INFO,
                    0,
                    f"{len(states)} states from t0 {t0:.3f} s, rho {rho:.3f} m",
                    float(rho),
                ),
            )
        )

    def on_odometry(self, t: float, state: np.ndarray) -> None:
        """Measured state ``[p, v]`` (6,) at ``t`` [s, m, m/s].

        Held for the node; the revisions start from the intended state, the one the
        neighbours hold, so that what they checked against stays true.
        """
        s = np.asarray(state, dtype=float)
        if s.shape != (6,) or not np.all(np.isfinite(s)):
            raise ValueError(f"odometry state must be a finite (6,) array, got {s!r}")
        self._odom = (float(t), s)

    def conflict_request(self, now: float, peer: int | None = None) -> None:
        """None: the method asks no conflict-resolution service and exchanges nothing."""
        return None

    # --- cycle --------------------------------------------------------------------------
    def tick(self, now: float) -> Actions:
        """Expire silent peers, then revise the intended trajectory (module docstring)."""
        cpu0 = time.process_time()
        n_adopted = len(self.adoptions)
        events = self._expire(now)
        if self.intended is not None:
            events += self._cycle(now)
        self.cycle_cpu_s.append(time.process_time() - cpu0)
        return Actions(adoptions=tuple(self.adoptions[n_adopted:]), events=tuple(events))

    def _expire(self, now: float) -> list:
        out = []
        for uid in sorted(self._peers):
            view = self._peers[uid]
            if view.expires_at < now:
                del self._peers[uid]
                self.stats.counts[EventCode.PEER_EXPIRED.value] += 1
                out.append(
                    ProtocolEvent(
                        EventCode.PEER_EXPIRED,
                        Level.WARN,
                        uid,
                        f"look-ahead seq {view.la.sequence} expired",
                        now - view.expires_at,
                    )
                )
        return out

    def obstacles(self, now: float) -> tuple[int, np.ndarray, Obstacles, np.ndarray]:
        """(k_a, own window, the obstacles in reach, their tube radii) at ``now``."""
        cfg = self.config
        k_a = grid_index(now, cfg.dt) + cfg.lead_steps
        n1 = cfg.horizon + 1
        mine = self.intended.at_steps(np.arange(k_a, k_a + n1))
        views = [v for _, v in sorted(self._peers.items()) if v.expires_at >= now]
        if not views:
            return (
                k_a,
                mine,
                Obstacles(np.zeros(0, int), np.zeros((0, n1, 6)), np.zeros(0, int)),
                np.zeros(0),
            )
        theirs = np.stack([peer_window(v.la, k_a, n1, cfg.dt) for v in views])
        near = np.flatnonzero(in_reach(mine, theirs, cfg.reach))
        ids = np.array([views[i].la.uas_id for i in near], dtype=np.int64)
        high = np.array(
            [
                outranks(views[i].la.priority, views[i].la.uas_id, cfg.priority, self.uas_id)
                for i in near
            ],
            dtype=bool,
        )
        steps = np.where(high, n1, cfg.yield_guard_steps + 1).astype(np.int64)
        rhos = np.array([cfg.tube_radius(views[i].la.rho) for i in near])
        return k_a, mine, Obstacles(ids, theirs[near], steps), rhos

    def _cycle(self, now: float) -> list:
        cfg = self.config
        self.stats.counts["cycles"] += 1
        k_a, mine, obstacles, rhos = self.obstacles(now)
        limit = cfg.resolve_delta
        plan = self.intended.plan
        rho = cfg.tube_radius(plan.rho)
        x_plan = plan.at_steps(np.arange(k_a, k_a + cfg.horizon + 1))
        offset = np.abs(mine[:, 0:3] - x_plan[:, 0:3])
        # A trajectory that ends the window in the tube is on its way back: kept while clear.
        returns = float(np.max(offset[-1])) <= rho + 1e-6
        is_clear = clear(mine, obstacles, limit, cfg.dt)
        if is_clear and returns:
            self.stats.counts["kept"] += 1
            return []
        x_plan = self._way_back(x_plan, mine[0], rho)
        x_plan[0] = mine[0]
        if obstacles.count == 0:
            # Out of the tube with nobody near: the way back checks against nothing.
            res = self.planner.plan_free(x_plan, rho)
        else:
            res = self.planner.plan(x_plan, mine, rho, obstacles, rhos)
        for key in ("lp_solves", "repairs", "swaps"):
            self.stats.counts[key] += getattr(res, key)
        if res.status is PlanStatus.CLEAR:
            return self._adopt(k_a, res.states, obstacles, OutcomeCode.REVISED, "revised")
        if res.status is PlanStatus.TUBE_EXIT:
            self.stats.counts["tube_exits"] += 1
            return self._adopt(k_a, res.states, obstacles, OutcomeCode.REVISED, "tube exit")
        if is_clear:
            self.stats.counts["kept"] += 1
            return []
        brake = brake_to_hover(self.model, mine[0], cfg.horizon)
        if clear(brake, obstacles, limit, cfg.dt):
            self.stats.counts["fallbacks"] += 1
            return self._adopt(k_a, brake, obstacles, OutcomeCode.FAILED, "braked to hover")
        # Nothing passes: fly what keeps the most distance, and say so.
        self.stats.counts["uncleared"] += 1
        tries = [
            (clearance(mine, obstacles, cfg.dt), 0, mine),
            (clearance(brake, obstacles, cfg.dt), 1, brake),
        ]
        if res.states is not None:
            tries.append((res.clearance, 2, res.states))
        gap, which, states = max(tries, key=lambda t: (t[0], -t[1]))
        event = ProtocolEvent(
            EventCode.CAMPC_FAILED,
            Level.ERROR,
            0,
            f"no trajectory clear of {obstacles.count} neighbours",
            gap,
        )
        self.stats.counts[EventCode.CAMPC_FAILED.value] += 1
        if which != 0:
            self._adopt(k_a, states, obstacles, OutcomeCode.FAILED, "uncleared")
        return [event]

    def _way_back(self, x_plan: np.ndarray, start: np.ndarray, rho: float) -> np.ndarray:
        """Tube centres from ``start`` back to the plan when it starts outside the tube.

        The start's offset from the plan decays linearly to zero over
        :attr:`MultiConfig.return_steps`; inside the tube the plan is returned as it is.
        """
        off = start[0:3] - x_plan[0, 0:3]
        if float(np.max(np.abs(off))) <= rho:
            return x_plan
        fade = np.clip(1.0 - np.arange(x_plan.shape[0]) / self.config.return_steps, 0.0, 1.0)
        out = x_plan.copy()
        out[:, 0:3] += fade[:, None] * off[None, :]
        out[:, 3:6] -= (
            (fade > 0.0)[:, None] * off[None, :] / (self.config.return_steps * self.config.dt)
        )
        return out

    def _adopt(
        self, k_a: int, states: np.ndarray, obstacles: Obstacles, outcome: OutcomeCode, why: str
    ) -> list:
        """Fly ``states`` from ``k_a``; record the adoption (``why`` in the stats)."""
        cfg = self.config
        self.intended.adopt(k_a, states, cfg.tube_radius(self.intended.plan.rho))
        self.stats.counts["adopted"] += 1
        self.stats.counts[f"adopted {why}"] += 1
        gaps = np.max(np.abs(obstacles.states[:, :, 0:3] - states[None, :, 0:3]), axis=2)
        i = int(np.argmin(gaps.min(axis=1))) if obstacles.count else -1
        theirs = obstacles.states[i] if i >= 0 else states
        centres = self.intended.plan.at_steps(np.arange(k_a, k_a + cfg.horizon + 1))[:, 0:3]
        self.adoptions.append(
            Adoption(
                self._sequence,
                int(obstacles.ids[i]) if i >= 0 else 0,
                "multi",
                outcome,
                k_a,
                states.copy(),
                theirs.copy(),
                centres,
                float(gaps[i].min()) if i >= 0 else float("inf"),
            )
        )
        return []


def make_multi_agents(plans: Mapping, base: MultiConfig) -> dict[int, MultiAgent]:
    """One agent per plan, ``base``'s settings with the plan's id and priority, plan set.

    ``plans``: uas_id -> :class:`~l2f_deconflict.protocol.fleet_sim.PlanSpec`.
    """
    agents = {}
    for uid, spec in sorted(plans.items()):
        agents[uid] = MultiAgent(replace(base, uas_id=uid, priority=spec.priority))
        agents[uid].set_plan(spec.t0, spec.dt, spec.states, spec.rho)
    return agents
