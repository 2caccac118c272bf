"""An in-process fleet of protocol agents in simulated time (no ROS, no threads).

Each UAS cycles every ``cycle_s`` at its own phase; after a cycle its look-ahead and any
proposal or outcome go to every other agent (shared topics) after ``latency_s``, or at
once with zero latency (then a whole exchange completes inside the low's cycle, which
is what :func:`run_fleet` times). The conflict-resolution service is emulated by a
policy object that may be switched off (``service_up``), so the fallback path runs.
Used by the protocol's tests and by ``benchmarks/bench_protocol.py``.
"""

from __future__ import annotations

import heapq
import itertools
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from l2f_core.min_jerk import rest_to_rest
from l2f_core.model import DoubleIntegrator
from l2f_deconflict.campc import CampcConfig
from l2f_deconflict.protocol.agent import ProtocolAgent
from l2f_deconflict.protocol.config import ProtocolConfig
from l2f_deconflict.protocol.grid import grid_index
from l2f_deconflict.protocol.messages import Actions, Adoption, LookAheadData
from l2f_deconflict.protocol.peers import min_separation
from l2f_deconflict.registry import make_policy


@dataclass(frozen=True)
class PlanSpec:
    """One UAS of the fleet: plan ``states`` (K, 6) from ``t0`` at ``dt``, tube ``rho``."""

    t0: float
    dt: float
    states: np.ndarray
    rho: float
    priority: int


def converging_fleet(n: int, seed: int = 0, dt: float = 0.1) -> dict[int, PlanSpec]:
    """N UAS on a circle of radius 1.5 m crossing its centre at once (a multi-UAS conflict).

    Starts spread evenly (+-0.05 rad jitter), goals opposite (+-2 cm), 6 s rest-to-rest
    legs from t = 2.0-2.1 s; UAS i+1 has tube 0.06 + 0.01 i m and priority i+1.
    """
    rng = np.random.default_rng(seed)
    plans = {}
    for i in range(n):
        a = 2 * np.pi * i / n + rng.uniform(-0.05, 0.05)
        s = np.array([1.5 * np.cos(a), 1.5 * np.sin(a), 1.0])
        e = np.array([-s[0], -s[1], 1.0]) + np.r_[rng.uniform(-0.02, 0.02, 2), 0.0]
        p, v = rest_to_rest(s, e, 6.0, dt)
        plans[i + 1] = PlanSpec(
            2.0 + rng.uniform(0, 0.1), dt, np.hstack([p, v]), 0.06 + 0.01 * i, i + 1
        )
    return plans


@dataclass(frozen=True)
class FleetSimConfig:
    """Settings of :func:`run_fleet`.

    Attributes
    ----------
    duration_s : float
        Simulated time [s], from ``start_s``.
    start_s : float
        First cycle [s].
    cycle_s : float
        Cycle period of every agent [s].
    phases : mapping uas_id -> float, optional
        Offset of each agent's cycles within a period [s] (default spread evenly).
    latency_s : float
        Delivery delay of every message [s] (0: immediate).
    policy : str
        Policy that emulates the conflict-resolution service.
    service_up : callable(t) -> bool
        Whether the service answers at time t (False: the agent falls back locally).
    drop : callable(kind, message) -> bool
        Messages to lose (kind: "lookahead", "proposal", "outcome").
    warm_up : bool
        Build and solve every agent's CA-MPCs once before the first cycle
        (:meth:`ProtocolAgent.warm_up`), as the nodes do at start-up; otherwise an agent
        builds each on its first use, inside an exchange.
    """

    duration_s: float = 10.0
    start_s: float = 0.0
    cycle_s: float = 0.1
    phases: Mapping[int, float] | None = None
    latency_s: float = 0.0
    policy: str = "greedy"
    service_up: Callable[[float], bool] = field(default=lambda t: True)
    drop: Callable[[str, object], bool] = field(default=lambda kind, msg: False)
    warm_up: bool = False


@dataclass
class FleetRun:
    """What a run produced.

    Attributes
    ----------
    flown : dict uas_id -> dict step -> (6,) array
        Step 0 of each look-ahead published (the intended state at that step when flown).
    agents : dict uas_id -> ProtocolAgent
        The agents after the run (their ``adoptions`` and ``stats``).
    events : list of (t, uas_id, ProtocolEvent)
        Every event.
    exchange_wall_s : list of float
        Wall time of each low cycle that started an exchange, from its start (look-ahead
        already received) to the revised setpoint (zero latency only: the whole exchange).
    cycle_wall_s : list of float
        Wall time of every cycle.
    flight_cpu_s : float
        Process time of the flight [s]: from the first cycle to the last (not the agents'
        construction and warm-up).
    """

    flown: dict[int, dict[int, np.ndarray]]
    agents: dict[int, ProtocolAgent]
    events: list
    exchange_wall_s: list[float]
    cycle_wall_s: list[float]
    flight_cpu_s: float = 0.0

    def pair_min_separation(self, a: int, b: int, between_samples: bool = False) -> float:
        """``min_k |p_a,k - p_b,k|_inf`` over the steps both flew [m] (inf: none shared).

        ``between_samples``: along the ZOH trajectories between consecutive shared steps.
        """
        common = sorted(set(self.flown[a]) & set(self.flown[b]))
        if not common:
            return float("inf")
        pa = np.array([self.flown[a][k] for k in common])
        pb = np.array([self.flown[b][k] for k in common])
        if not between_samples:
            return min_separation(pa, pb)
        if np.any(np.diff(common) != 1):
            raise ValueError("between_samples needs consecutive shared steps")
        return min_separation(pa, pb, self.agents[a].config.dt)

    def tube_excess(self, uas: int) -> float:
        """``max_k |p_k - plan p_k|_inf - rho`` over the flown steps [m]."""
        agent = self.agents[uas]
        ks = np.array(sorted(self.flown[uas]))
        p = np.array([self.flown[uas][k][0:3] for k in ks])
        plan = agent.intended.plan
        return float(np.max(np.abs(p - plan.at_steps(ks)[:, 0:3])) - plan.rho)

    def adoptions(self) -> list[Adoption]:
        """Every adoption of every agent."""
        return [a for ag in self.agents.values() for a in ag.adoptions]


def make_agents(
    plans: Mapping[int, PlanSpec], base: ProtocolConfig, campc: CampcConfig | None = None
) -> dict[int, ProtocolAgent]:
    """One agent per plan, sharing ``base``'s settings except id and priority.

    ``campc``: the CA-MPC settings of every agent (``CampcConfig.smooth()`` for the
    nodes' ``smooth_inputs``); None: the paper's LP.
    """
    agents = {}
    for uid, spec in sorted(plans.items()):
        cfg = ProtocolConfig(**{**base.__dict__, "uas_id": uid, "priority": spec.priority})
        agents[uid] = ProtocolAgent(cfg, epoch=uid, campc_config=campc)
        agents[uid].set_plan(spec.t0, spec.dt, spec.states, spec.rho)
    return agents


NO_EXCHANGE = Actions()
"""What :func:`start_exchange` returns when the agent has no conflict to resolve."""


def deliver(agent: ProtocolAgent, kind: str, message, now: float) -> Actions:
    """Hand a received message to ``agent`` at ``now`` (kind: lookahead, proposal, outcome).

    The one message dispatch of every in-process fleet (:func:`run_fleet` and
    :mod:`l2f_sim.lockstep`), as the CA-MPC node's subscriptions do it.
    """
    if kind == "lookahead":
        return agent.on_lookahead(message, now)
    if kind == "proposal":
        return agent.on_proposal(message, now)
    if kind == "outcome":
        return agent.on_outcome(message, now)
    raise ValueError(f"kind must be lookahead, proposal or outcome, got {kind!r}")


def start_exchange(
    agent: ProtocolAgent,
    policy,
    now: float,
    service_up: Callable[[float], bool] = lambda t: True,
) -> Actions:
    """Step 1-2 of a cycle: the agent's conflict, the policy's decisions, the exchange.

    ``service_up(now)`` False (asked only when there is a conflict): the conflict-
    resolution service does not answer and the agent decides with its fallback policy.
    Returns :data:`NO_EXCHANGE` without a conflict.
    """
    req = agent.conflict_request(now)
    if req is None:
        return NO_EXCHANGE
    if service_up(now):
        d, name, why = policy.decide(req.case), policy.name, ""
    else:
        d, name, why = None, "", "service unavailable"
    return agent.begin_exchange(req, d, name, now, why)


def run_fleet(
    plans: Mapping[int, PlanSpec],
    base: ProtocolConfig,
    sim: FleetSimConfig = FleetSimConfig(),
    campc: CampcConfig | None = None,
    agents: Mapping | None = None,
) -> FleetRun:
    """Fly the protocol of a fleet in simulated time (see the module docstring).

    ``campc``: as :func:`make_agents`. ``agents``: the agents to fly instead, their plans
    set (any class with the agent's look-ahead interface, e.g. those of
    :func:`l2f_deconflict.multi.make_multi_agents`); ``base`` then gives the grid's dt.
    """
    agents = make_agents(plans, base, campc) if agents is None else dict(agents)
    ids = sorted(agents)
    phases = sim.phases or {u: sim.cycle_s * i / len(ids) for i, u in enumerate(ids)}
    policy = make_policy(sim.policy, DoubleIntegrator(dt=base.dt), seed=0)
    queue: list = []
    tie = itertools.count()
    run = FleetRun({u: {} for u in ids}, agents, [], [], [])

    def send(t: float, src: int, actions: Actions) -> None:
        for e in actions.events:
            run.events.append((t, src, e))
        for kind, msgs in (("proposal", actions.proposals), ("outcome", actions.outcomes)):
            for m in msgs:
                if not sim.drop(kind, m):
                    heapq.heappush(queue, (t + sim.latency_s, next(tie), kind, src, m))

    def deliver_until(t: float) -> None:
        while queue and queue[0][0] <= t + 1e-12:
            t_msg, _, kind, src, m = heapq.heappop(queue)
            for uid in ids:
                if uid == src:
                    continue
                send(t_msg, uid, deliver(agents[uid], kind, m, t_msg))

    cycles = []
    n_cycles = int(np.floor(sim.duration_s / sim.cycle_s))
    for m in range(n_cycles):
        for uid in ids:
            cycles.append((sim.start_s + m * sim.cycle_s + phases[uid], uid))
    cycles.sort()
    if sim.warm_up:
        for ag in agents.values():
            ag.warm_up()
    cpu0 = time.process_time()
    for now, uid in cycles:
        deliver_until(now)
        ag = agents[uid]
        w0 = time.perf_counter()
        send(now, uid, ag.tick(now))
        acts = start_exchange(ag, policy, now, sim.service_up)
        started = bool(acts.proposals)
        if acts is not NO_EXCHANGE:
            send(now, uid, acts)
            if sim.latency_s == 0.0:
                deliver_until(now)
        ag.setpoint(now)
        wall = time.perf_counter() - w0
        run.cycle_wall_s.append(wall)
        if started and sim.latency_s == 0.0 and not ag.busy:
            run.exchange_wall_s.append(wall)
        la: LookAheadData | None = ag.lookahead(now)
        if la is not None:
            run.flown[uid][grid_index(now, base.dt)] = la.states[0].copy()
            if not sim.drop("lookahead", la):
                heapq.heappush(queue, (now + sim.latency_s, next(tie), "lookahead", uid, la))
    run.flight_cpu_s = time.process_time() - cpu0
    return run
