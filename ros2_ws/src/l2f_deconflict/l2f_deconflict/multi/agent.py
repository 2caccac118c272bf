"""One UAS of the multi-UAS method (:class:`MultiAgent`): one CA-MPC a cycle, no exchanges.

It offers the look-ahead interface of :class:`~l2f_deconflict.protocol.ProtocolAgent`
(``set_plan``, ``on_odometry``, ``on_lookahead``, ``lookahead``, ``tick``,
``setpoint``, ``conflict_request``), so the in-process fleet and the nodes host either.
Each :meth:`tick`, at grid step k, it commits its look-ahead from
``k_a = k + lead_steps``. Every committed look-ahead ends at rest
(:func:`~l2f_deconflict.multi.fallback.stop_tail`) and is adopted only once it is clear
of every committed look-ahead the UAS holds; so the one already committed stays clear
(both sides hover where theirs end) and is always there to fall back on:

1. stack the fresh look-aheads of all neighbours on the window and keep those in reach
   (:mod:`~l2f_deconflict.multi.screening`): the obstacles, each over the whole window;
2. extend: the wish (the plan on the lane of its heading,
   :mod:`~l2f_deconflict.multi.lanes`, overwritten by the revisions adopted) one step
   further, braked to rest at the window's end, if it is clear
   (:mod:`~l2f_deconflict.multi.check`) and within the velocity and acceleration bounds;
   where its first conflict lies :attr:`MultiConfig.patience_steps` ahead or more, wait
   on the committed look-ahead instead, while that moves on as far;
3. otherwise, from inside the tube, the other lanes of the tube, nearest first
   (:mod:`~l2f_deconflict.multi.lane_change`, no LP); then the CA-MPC against the
   obstacles (:mod:`~l2f_deconflict.multi.planner`) in the tube around the plan flown
   as late as the UAS is, with the faces of the window it means to fly and then of
   that window shifted ahead of or beside it
   (:func:`~l2f_deconflict.multi.faces.restart_windows`), then in widened tubes, then on
   a layer above or below (:attr:`MultiConfig.layer_m`); the first revision whose
   stopped look-ahead is clear is adopted;
   at most :attr:`MultiConfig.cycle_lp_budget` LPs a cycle: a search cut short goes on
   with its next try on the next cycle (:attr:`search_from`);
4. otherwise hold: the committed look-ahead brakes to rest. Where it is no longer clear
   of a higher-ranked neighbour (:mod:`~l2f_deconflict.multi.priority`; a delayed or
   lost look-ahead) the UAS brakes along its path to hover if that is clear of them,
   and otherwise flies what keeps the most distance, counted in ``stats["uncleared"]``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from l2f_core.model import DoubleIntegrator
from l2f_deconflict.multi.check import Obstacles, clear, clearance, conflicts, within_bounds
from l2f_deconflict.multi.config import MultiConfig
from l2f_deconflict.multi.faces import restart_windows
from l2f_deconflict.multi.fallback import brake_to_hover, stopped
from l2f_deconflict.multi.lane_change import change_lane
from l2f_deconflict.multi.lanes import lane_ramp, laned
from l2f_deconflict.multi.planner import CyclePlanner, PlanStatus
from l2f_deconflict.multi.priority import id_hash, outranks
from l2f_deconflict.multi.screening import in_reach
from l2f_deconflict.multi.silent import silent_obstacles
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
from l2f_deconflict.protocol.peers import PeerTracking, PeerView, peer_window

LAG_TOLERANCE_M = 0.01
"""A longer lag must put the plan this much nearer to the UAS to be taken [m]."""
RAMP_STEPS = 10
"""Steps over which a lane's, a layered attempt's or a restart's offset grows to its full
length."""


class MultiAgent(PeerTracking, IntendedOutputs):
    """One UAS' side of the multi-UAS method (see the module docstring).

    Parameters
    ----------
    config : MultiConfig
        Settings.

    Attributes
    ----------
    stats : ProtocolStats
        Counts: ``cycles``, ``extended`` (the wish went on, no LP), ``waited`` (a
        conflict far ahead waited out, no LP), ``lane_changes`` (revisions onto another
        lane of the tube, no LP), ``unflyable`` (the wish beyond the
        bounds, an LP instead), ``lp_solves``, ``adopted`` (revisions and fallbacks),
        ``restarted`` (of them found with restarted faces), ``repairs``, ``swaps``,
        ``tube_exits`` (of them ``layered``), ``stop_refused`` (a revision clear but not
        once stopped), ``held`` (braking on the committed look-ahead; of them
        ``backed_off``: held without a search after one that found nothing,
        :attr:`MultiConfig.hold_backoff`), ``searches_continued`` (cycles that held
        because the LP budget ran out, the search going on next cycle), ``fallbacks``
        (braked to hover), ``uncleared``
        (no trajectory passed the check), ``lag_changes``, ``peer_expired``.
    adoptions : list of Adoption
        Every revision adopted (role ``"multi"``; a fallback has outcome ``FAILED``).
    cycle_cpu_s : list of float
        Process time of each :meth:`tick` [s].
    search_from : int
        The try the next cycle's search starts at (0: a new search).
    """

    def __init__(self, config: MultiConfig) -> None:
        self.config = config
        self.model = DoubleIntegrator(dt=config.dt, u_max=config.u_max, v_max=config.v_max)
        self.planner = CyclePlanner(config, self.model)
        self.intended: IntendedTrajectory | None = None
        self.wish: IntendedTrajectory | None = None
        self.lane_plan: PlanGrid | None = None
        self.ramp = np.zeros((0, 2))
        self.lag = 0
        self.backoff = 0
        self.backoff_left = 0
        self.search_from = 0
        self._peers = {}
        self._silent: dict[int, PeerView] = {}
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
        """Take a mission plan: the wish from now on; the committed look-ahead stays."""
        plan = PlanGrid(t0, dt, states, rho, self.config.dt)
        if self.intended is None:
            # Nothing is committed before the first cycle: hover at the plan's start.
            self.intended = IntendedTrajectory(plan)
            start = plan.states[:1].copy()
            start[:, 3:6] = 0.0
            self.intended.commit(plan.k_lo, start)
        else:
            self.intended.plan = plan  # what is committed stays: it was checked
        offset = self.config.lane_offset(plan.states, plan.rho)
        self.ramp = lane_ramp(plan, RAMP_STEPS)
        self.lane_plan = laned(plan, offset, RAMP_STEPS)
        self.wish = IntendedTrajectory(self.lane_plan)
        self.lag = self.search_from = 0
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
        """Expire silent peers, then commit the next look-ahead (module docstring)."""
        cpu0 = time.process_time()
        n_adopted = len(self.adoptions)
        events = self._expire(now)
        if self.intended is not None:
            events += self._cycle(now)
        self.cycle_cpu_s.append(time.process_time() - cpu0)
        return Actions(adoptions=tuple(self.adoptions[n_adopted:]), events=tuple(events))

    def _expire(self, now: float) -> list:
        """Forget peers whose look-ahead expired, or hold them until they count as silent.

        :attr:`MultiConfig.silent_after_s`; a silent peer heard again is a peer again.
        """
        for uid in [u for u in self._silent if u in self._peers]:
            del self._silent[uid]
        out = []
        for uid in sorted(self._peers):
            view = self._peers[uid]
            if view.expires_at < now:
                del self._peers[uid]
                kept = ""
                if self.config.silent_after_s > 0.0:
                    self._silent[uid] = view
                    kept = f": its path is avoided once unheard {self.config.silent_after_s} s"
                self.stats.counts[EventCode.PEER_EXPIRED.value] += 1
                out.append(
                    ProtocolEvent(
                        EventCode.PEER_EXPIRED,
                        Level.WARN,
                        uid,
                        f"look-ahead seq {view.la.sequence} expired{kept}",
                        now - view.expires_at,
                    )
                )
        return out

    def obstacles(self, now: float) -> tuple[int, np.ndarray, Obstacles, np.ndarray, np.ndarray]:
        """The cycle's inputs at ``now``.

        (k_a, own committed window, the obstacles in reach, their tube radii, which of
        them outrank this UAS). The paths of silent peers (:mod:`~l2f_deconflict.multi.silent`,
        :attr:`MultiConfig.silent_after_s`) are obstacles too, and outrank it: they are
        never expected to move away.
        """
        cfg = self.config
        k_a = grid_index(now, cfg.dt) + cfg.lead_steps
        n1 = cfg.horizon + 1
        mine = self.intended.at_steps(np.arange(k_a, k_a + n1))
        views = [v for _, v in sorted(self._peers.items()) if v.expires_at >= now]
        ids, states, rhos, high = [], [], [], []
        if views:
            theirs = np.stack([peer_window(v.la, k_a, n1, cfg.dt) for v in views])
            near = np.flatnonzero(in_reach(mine, theirs, cfg.reach))
            ids.append(np.array([views[i].la.uas_id for i in near], dtype=np.int64))
            states.append(theirs[near])
            rhos.append(np.array([cfg.tube_radius(views[i].la.rho) for i in near]))
            high.append(
                np.array(
                    [
                        outranks(
                            views[i].la.priority, views[i].la.uas_id, cfg.priority, self.uas_id
                        )
                        for i in near
                    ],
                    dtype=bool,
                )
            )
        if self._silent:
            silent = self._silent_in_reach(mine, now)
            ids.append(silent.ids)
            states.append(silent.states)
            rhos.append(
                np.array([cfg.tube_radius(self._silent[int(u)].la.rho) for u in silent.ids])
            )
            high.append(np.ones(silent.count, dtype=bool))
        if not ids:
            none = Obstacles(np.zeros(0, int), np.zeros((0, n1, 6)))
            return k_a, mine, none, np.zeros(0), np.zeros(0, dtype=bool)
        obstacles = Obstacles(np.concatenate(ids), np.concatenate(states))
        return k_a, mine, obstacles, np.concatenate(rhos), np.concatenate(high)

    def _silent_in_reach(self, mine: np.ndarray, now: float) -> Obstacles:
        """The points of the paths of peers silent at ``now`` in reach of the window ``mine``."""
        cfg = self.config
        # Samples this far apart keep resolve_delta - spacing / 2 >= delta from the path.
        spacing = cfg.separation_margin if cfg.separation_margin > 0 else 0.1 * cfg.delta
        silent = {
            uid: view.la
            for uid, view in self._silent.items()
            if now - view.received_at >= cfg.silent_after_s
        }
        silent = silent_obstacles(silent, mine.shape[0], spacing)
        return silent.subset(in_reach(mine, silent.states, cfg.reach))

    def _stopped(self, states: np.ndarray) -> np.ndarray:
        """``states`` braked to rest over the window's last :attr:`MultiConfig.stop_steps`."""
        return stopped(self.model, states, self.config)

    def _cycle(self, now: float) -> list:
        cfg = self.config
        counts = self.stats.counts
        counts["cycles"] += 1
        k_a, mine, obstacles, rhos, high = self.obstacles(now)
        limit = cfg.resolve_delta
        wish = self.wish.at_steps(np.arange(k_a, k_a + cfg.horizon + 1))
        # The wish goes on from the committed state unless the UAS has held or braked.
        goes_on = float(np.max(np.abs(wish[0] - mine[0]))) <= 1e-9
        if goes_on:
            extended = self._stopped(wish)
            if not within_bounds(extended, cfg.u_max, cfg.v_max, cfg.dt):
                counts["unflyable"] += 1  # a return blend beyond the limits: the LP instead
            else:
                first = conflicts(extended, obstacles, limit, cfg.dt)
                first = first[first >= 0]
                if first.size == 0:
                    counts["extended"] += 1
                    self.intended.commit(k_a, extended)
                    self.backoff = self.backoff_left = self.search_from = 0
                    return []
                if self._can_wait(k_a, int(first.min())) and clear(mine, obstacles, limit, cfg.dt):
                    counts["waited"] += 1
                    self.search_from = 0
                    return []
        if self.backoff_left > 0 and clear(mine, obstacles.subset(high), limit, cfg.dt):
            # The last search found nothing: hold a few cycles before the next one.
            self.backoff_left -= 1
            counts["held"] += 1
            counts["backed_off"] += 1
            return []
        res = self._replan(k_a, mine, wish if goes_on else mine, obstacles, rhos)
        if self.search_from:
            counts["searches_continued"] += 1  # the LP budget ran out: on next cycle
        else:
            found = res is not None
            self.backoff = 0 if found else min(max(1, 2 * self.backoff), cfg.hold_backoff)
            self.backoff_left = max(self.backoff - 1, 0)
        if res is not None:
            status, revision, committed = res
            why = {PlanStatus.CLEAR: "revised", PlanStatus.TUBE_EXIT: "tube exit"}[status]
            if status is PlanStatus.TUBE_EXIT:
                counts["tube_exits"] += 1
            self.wish.adopt(k_a, revision, cfg.tube_radius(self.wish.plan.rho))
            return self._adopt(k_a, committed, obstacles, OutcomeCode.REVISED, why)
        # Nothing new is clear: the committed look-ahead brakes to rest. It was clear of
        # every look-ahead when adopted and they were checked against it since; one that
        # was not (a delayed or lost message) is a lower-ranked UAS' to resolve.
        higher = obstacles.subset(high)
        if clear(mine, higher, limit, cfg.dt):
            counts["held"] += 1
            return []
        brake = brake_to_hover(self.model, mine[0], cfg.horizon)
        if clear(brake, higher, limit, cfg.dt):
            counts["fallbacks"] += 1
            return self._adopt(k_a, brake, obstacles, OutcomeCode.FAILED, "braked to hover")
        # Nothing passes: fly what keeps the most distance, and say so.
        counts["uncleared"] += 1
        gap, which, states = max(
            [
                (clearance(mine, obstacles, cfg.dt), 0, mine),
                (clearance(brake, obstacles, cfg.dt), 1, brake),
            ],
            key=lambda t: (t[0], -t[1]),
        )
        counts[EventCode.CAMPC_FAILED.value] += 1
        if which != 0:
            self._adopt(k_a, states, obstacles, OutcomeCode.FAILED, "uncleared")
        return [
            ProtocolEvent(
                EventCode.CAMPC_FAILED,
                Level.ERROR,
                0,
                f"no trajectory clear of {obstacles.count} neighbours",
                gap,
            )
        ]

    def _can_wait(self, k_a: int, first_conflict: int) -> bool:
        """Whether a conflict ``first_conflict`` steps into the extension can be waited out.

        It can when it starts :attr:`MultiConfig.patience_steps` or more into the window
        and the committed look-ahead still moves that far before it brakes: keeping it
        costs no speed now, and a neighbour's look-ahead often moves on by the next cycle.
        """
        cfg = self.config
        moving = self.intended.revised_until - cfg.stop_steps - k_a
        return first_conflict >= cfg.patience_steps and moving >= cfg.patience_steps

    def _replan(self, k_a, mine, faces_from, obstacles, rhos):
        """(status, revision, its stopped look-ahead), or None: none clear.

        From inside the tube, on fresh look-aheads (:meth:`_fresh`), another lane first
        (:func:`~l2f_deconflict.multi.lane_change.change_lane`). Then the CA-MPC from the
        committed state, in the tube around the (late) plan; when it finds nothing clear
        the layer above or below (:meth:`_layer`) is tried.
        """
        cfg = self.config
        counts = self.stats.counts
        rho = cfg.tube_radius(self.intended.plan.rho)
        x_plan = self._late_plan(k_a, mine[0]).at_steps(np.arange(k_a, k_a + cfg.horizon + 1))
        inside = float(np.max(np.abs(mine[0, 0:3] - x_plan[0, 0:3]))) <= rho
        if cfg.lane_changes and obstacles.count and inside and self._fresh(k_a, obstacles):
            changed = change_lane(
                cfg, self.model, mine[0], x_plan, self._ramp_at(k_a), rho, obstacles
            )
            if changed is not None:
                offset, revision, committed = changed
                counts["lane_changes"] += 1
                self.search_from = 0
                self.lane_plan = laned(self.intended.plan, offset, RAMP_STEPS)
                self.wish = IntendedTrajectory(self.lane_plan.delayed(self.lag))
                return PlanStatus.CLEAR, revision, committed
        x_plan = self._way_back(x_plan, mine[0], rho)
        x_plan[0] = mine[0]
        # (tube centres, faces from, in the tube, widened tubes, layered)
        tries = [(x_plan, faces_from, True, False, False)]
        if obstacles.count:
            restarts = restart_windows(
                x_plan, faces_from, cfg.face_restarts, cfg.restart_shift_m, RAMP_STEPS
            )
            tries += [(x_plan, f, True, False, False) for f in restarts]
            tries.append((x_plan, faces_from, False, True, False))
            if cfg.layer_m > 0.0:
                tries.append((*self._layer(x_plan, faces_from), True, True, True))
        budget, spent = cfg.cycle_lp_budget, 0
        start, self.search_from = min(self.search_from, len(tries) - 1), 0
        for i, (centres, faces, in_tube, widen, layered) in enumerate(tries):
            if i < start:
                continue
            if budget and spent >= budget:
                self.search_from = i
                return None
            if obstacles.count == 0:
                res = self.planner.plan_free(centres, rho)
            else:
                res = self.planner.plan(
                    centres, faces, rho, obstacles, rhos, in_tube, widen, max(budget - spent, 0)
                )
            spent += res.lp_solves
            for key in ("lp_solves", "repairs", "swaps"):
                counts[key] += getattr(res, key)
            if res.states is None or res.status is PlanStatus.UNRESOLVED:
                continue
            committed = self._stopped(res.states)
            if clear(committed, obstacles, cfg.resolve_delta, cfg.dt):
                if layered:
                    counts["layered"] += 1
                    return PlanStatus.TUBE_EXIT, res.states, committed
                if 0 < i <= len(restarts):
                    counts["restarted"] += 1
                return res.status, res.states, committed
            counts["stop_refused"] += 1
        return None

    def _fresh(self, k_a: int, obstacles: Obstacles) -> bool:
        """Whether a lane change may be tried: the whole fleet heard, its look-aheads fresh.

        A look-ahead of every UAS of the fleet must be held (:attr:`MultiConfig.fleet_size`):
        one not heard from may fly the lane. Every obstacle's must be at most
        ``lead_steps`` old at this cycle: a revision leaves the committed look-ahead
        ``lead_steps`` after the cycle, so where the neighbours' look-aheads arrive within
        that, this UAS' own new one reaches them before it flies anything they have not
        seen; on a slower link a lane change, the largest revision, could meet one of
        theirs committed in the meantime, so only the CA-MPC's revisions are tried.
        """
        cfg = self.config
        if len(self._peers) + 1 < cfg.fleet_size:
            return False
        now = (k_a - cfg.lead_steps) * cfg.dt
        ages = [now - self._peers[int(u)].la.t0 for u in obstacles.ids if int(u) in self._peers]
        return max(ages, default=0.0) <= cfg.lead_steps * cfg.dt + 1e-9

    def _ramp_at(self, k_a: int) -> np.ndarray:
        """(N+1, 2) :func:`~l2f_deconflict.multi.lanes.lane_ramp` on the window from ``k_a``."""
        ks = np.arange(k_a, k_a + self.config.horizon + 1) - self.lag - self.intended.plan.k_lo
        outside = (ks < 0) | (ks >= len(self.ramp))
        ramp = self.ramp[np.clip(ks, 0, len(self.ramp) - 1)]
        ramp[outside, 1] = 0.0
        return ramp

    def _layer(self, x_plan: np.ndarray, faces_from: np.ndarray):
        """(tube centres, face window) raised or lowered by :attr:`MultiConfig.layer_m`.

        Half the fleet goes up, half down (the id hash's lowest bit); the offset grows
        linearly over :data:`RAMP_STEPS` from the start state.
        """
        up = id_hash(self.uas_id) & 1
        ramp = np.clip(np.arange(x_plan.shape[0]) / RAMP_STEPS, 0.0, 1.0)
        dz = (1.0 if up else -1.0) * self.config.layer_m * ramp
        centres, faces = x_plan.copy(), faces_from.copy()
        centres[1:, 2] += dz[1:]
        faces[1:, 2] += dz[1:]
        return centres, faces

    def _late_plan(self, k_a: int, start: np.ndarray) -> PlanGrid:
        """The plan as late as the UAS is: the delay that puts its lane nearest to ``start``.

        The lags searched are :attr:`MultiConfig.lag_search_steps` beyond the current one
        and half as many before it; the fewest steps within :data:`LAG_TOLERANCE_M` of the
        nearest win, since where the plan barely moves (its start) a longer lag is hardly
        nearer but costs its whole delay once the plan speeds up. A new lag restarts the
        wish on the lane that late. Returns the plan (the tube's centre) that late.
        """
        span = int(self.config.lag_search_steps)
        lags = np.arange(max(0, self.lag - span // 2), self.lag + span + 1)
        lane = self.lane_plan
        gaps = np.max(np.abs(lane.at_steps(k_a - lags)[:, 0:3] - start[None, 0:3]), axis=1)
        best = int(lags[int(np.argmax(gaps <= gaps.min() + LAG_TOLERANCE_M))])
        if best != self.lag:
            self.lag = best
            self.wish = IntendedTrajectory(lane.delayed(best))
            self.stats.counts["lag_changes"] += 1
        return self.intended.plan.delayed(self.lag)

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
        self.intended.commit(k_a, states)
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
