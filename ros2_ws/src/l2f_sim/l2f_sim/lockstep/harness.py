"""The lockstep loop: a fleet's method in 10 Hz cycles, a lossy link, sampled vehicles.

Deterministic for a given seed: every UAS cycles at ``t_m = m * cycle_s`` in the order of
its id; each message it sends reaches every other UAS (or its addressee) ``delay_s``
later unless lost, with one loss draw per message and receiver from the run's seed, in
send order. A reactive method handles each message when it arrives (after the sender's
cycle when the delay is 0, at the vehicle step it falls in otherwise); the others find
it in their next cycle's inbox. Between cycles every vehicle tracks the method's setpoint,
handed to it at every flown sample (``sample_hz``): by default a double integrator with
the paper's limits (``|v_i| <= 2 m/s``, ``|u_i| <= 5.9 m/s^2``, 50 Hz), with ``physics``
the PyBullet Crazyflie of ``./l2f sim`` and its controller (60 Hz samples, four physics
steps each); :mod:`l2f_sim.lockstep.vehicles`. The flown samples are the vehicles'
states at those steps.

CPU: ``time.process_time`` around each call of a UAS' method (its cycle and the messages
it handles until its next cycle), per UAS per cycle.
"""

from __future__ import annotations

import heapq
import itertools
import time
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from l2f_deconflict.protocol.fleet_sim import PlanSpec
from l2f_sim.lockstep.methods import FleetMethod, Message
from l2f_sim.lockstep.plans import goal, plan_state, plans_duration
from l2f_sim.lockstep.vehicles import Fleet, ModelFleet, PhysicsFleet

REACHED_M = 0.1
"""A UAS has reached its goal within this distance [m, Euclidean]."""
PHYSICS_SAMPLE_HZ = 60.0
"""Flown-sample rate with physics [Hz]: the fastest >= 50 Hz that divides 240 Hz into
whole physics steps."""


@dataclass(frozen=True)
class HarnessConfig:
    """Settings of :func:`fly`.

    Attributes
    ----------
    cycle_s : float
        Cycle of every UAS' method [s].
    sample_hz : float
        Vehicle integration and flown-sample rate [Hz] (a whole number of steps per cycle).
    delay_s : float
        Delivery delay of every message [s].
    loss : float
        Probability that a message is lost, per receiver, in [0, 1).
    tail_s : float
        Flight goes on this long after the last plan ends [s], unless every UAS is at its
        goal and at rest earlier.
    v_max, u_max : float
        The vehicles' per-axis velocity [m/s] and acceleration [m/s^2] limits.
    kp, kd : float
        Tracking gains [1/s^2, 1/s] of the double integrator.
    physics : bool
        Fly the PyBullet Crazyflies instead of the double integrator; ``sample_hz`` must
        then divide the physics rate (240 Hz).
    """

    cycle_s: float = 0.1
    sample_hz: float = 50.0
    delay_s: float = 0.0
    loss: float = 0.0
    tail_s: float = 6.0
    v_max: float = 2.0
    u_max: float = 5.9
    kp: float = 25.0
    kd: float = 10.0
    physics: bool = False

    def __post_init__(self) -> None:
        for name in ("cycle_s", "sample_hz", "v_max", "u_max", "kp", "kd"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        for name in ("delay_s", "tail_s"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {value}")
        if not (0.0 <= self.loss < 1.0):
            raise ValueError(f"loss must be in [0, 1), got {self.loss}")
        steps = self.cycle_s * self.sample_hz
        if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
            raise ValueError(
                f"sample_hz {self.sample_hz} must give a whole number of steps per cycle_s "
                f"{self.cycle_s}"
            )
        if self.physics and PhysicsFleet.physics_hz() % round(self.sample_hz) != 0:
            raise ValueError(
                f"sample_hz {self.sample_hz} must divide the physics rate "
                f"{PhysicsFleet.physics_hz()} Hz with physics"
            )

    @classmethod
    def with_physics(cls, **kwargs) -> HarnessConfig:
        """Settings that fly the PyBullet Crazyflies, sampled at 60 Hz."""
        return cls(physics=True, sample_hz=PHYSICS_SAMPLE_HZ, **kwargs)


@dataclass
class FlownRun:
    """What a run flew and spent.

    Attributes
    ----------
    t : (T,) array
        Sample times [s].
    uas_ids : (U,) int64 array
    positions, velocities : (U, T, 3) arrays [m, m/s]
    cpu_s : (U, C) array
        Process time of each UAS' method per cycle [s].
    messages, bytes_sent : (U,) int arrays
        Messages sent and their serialised size per UAS.
    lost : int
        Deliveries lost on the link.
    """

    t: np.ndarray
    uas_ids: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    cpu_s: np.ndarray
    messages: np.ndarray
    bytes_sent: np.ndarray
    lost: int


class Link:
    """The shared link: delayed delivery, seeded loss draws, a time-ordered queue."""

    def __init__(self, ids: list[int], delay_s: float, loss: float, seed: int) -> None:
        self.ids = ids
        self.delay_s = delay_s
        self.loss = loss
        self.rng = np.random.default_rng([int(seed), 0x11F])  # the link's own stream
        self.queue: list = []
        self.tie = itertools.count()
        self.lost = 0

    def send(self, now: float, message: Message) -> None:
        """Queue ``message`` for every receiver that does not lose it."""
        receivers = [message.to] if message.to is not None else self.ids
        for uid in receivers:
            if uid == message.sender:
                continue
            if self.loss > 0.0 and self.rng.random() < self.loss:
                self.lost += 1
                continue
            heapq.heappush(self.queue, (now + self.delay_s, next(self.tie), uid, message))

    def due(self, t: float):
        """Pop the next delivery at or before ``t``: (time, receiver, message), or None."""
        if self.queue and self.queue[0][0] <= t + 1e-9:
            t_msg, _, uid, message = heapq.heappop(self.queue)
            return t_msg, uid, message
        return None


def draws(seed: int, n: int, loss: float) -> np.ndarray:
    """The first ``n`` loss decisions of a run's link (True: lost); for reproducibility."""
    rng = np.random.default_rng([int(seed), 0x11F])
    return rng.random(n) < loss


def fly(
    plans: Mapping[int, PlanSpec],
    method: FleetMethod,
    delta: float,
    seed: int,
    config: HarnessConfig = HarnessConfig(),
) -> FlownRun:
    """Fly ``plans`` with ``method`` (see the module docstring); vehicles start at rest."""
    ids = sorted(plans)
    method.start(plans, delta, seed)
    link = Link(ids, config.delay_s, config.loss, seed)
    start = np.array([plan_state(plans[u], 0.0)[0][0] for u in ids], dtype=float)
    vehicles: Fleet = PhysicsFleet(start, ids) if config.physics else ModelFleet(start, config)
    try:
        return _fly(plans, method, config, ids, vehicles, link)
    finally:
        vehicles.close()


def _fly(plans, method, config, ids, vehicles, link) -> FlownRun:
    index = {u: i for i, u in enumerate(ids)}
    n = len(ids)
    inbox: dict[int, list[Message]] = {u: [] for u in ids}
    x = vehicles.states()
    goals = np.array([goal(plans[u]) for u in ids])
    steps = round(config.cycle_s * config.sample_hz)
    h = config.cycle_s / steps
    end = plans_duration(plans) + config.tail_s
    n_cycles = int(np.ceil(end / config.cycle_s - 1e-9))
    cpu = np.zeros((n, n_cycles))
    sent = np.zeros(n, dtype=np.int64)
    sent_bytes = np.zeros(n, dtype=np.int64)
    times, flown_p, flown_v = [0.0], [x[:, 0:3].copy()], [x[:, 3:6].copy()]
    cycle = 0

    def send(uid: int, now: float, messages: list[Message]) -> None:
        for m in messages:
            sent[index[uid]] += 1
            sent_bytes[index[uid]] += int(m.size_bytes)
            link.send(now, m)

    def deliver(t: float) -> None:
        while (item := link.due(t)) is not None:
            t_msg, uid, message = item
            if not method.reactive:
                inbox[uid].append(message)
                continue
            c0 = time.process_time()
            out = method.on_message(uid, t_msg, message)
            cpu[index[uid], cycle] += time.process_time() - c0
            send(uid, t_msg, out)

    for cycle in range(n_cycles):
        now = cycle * config.cycle_s
        deliver(now)
        for u in ids:
            got, inbox[u] = inbox[u], []
            c0 = time.process_time()
            out = method.cycle(u, now, got, x[index[u]].copy())
            cpu[index[u], cycle] += time.process_time() - c0
            send(u, now, out)
            deliver(now)
        for s in range(steps):
            t = now + s * h
            if s > 0:
                deliver(t)
            vehicles.advance(lambda t: [method.setpoint(u, t) for u in ids], t, h)
            x = vehicles.states()
            times.append(now + (s + 1) * h)
            flown_p.append(x[:, 0:3].copy())
            flown_v.append(x[:, 3:6].copy())
        at_rest = np.all(np.linalg.norm(x[:, 3:6], axis=1) < 0.02)
        at_goal = np.all(np.linalg.norm(x[:, 0:3] - goals, axis=1) <= REACHED_M / 2)
        if times[-1] > plans_duration(plans) + 0.5 and at_rest and at_goal:
            break
    cpu = cpu[:, : cycle + 1]
    return FlownRun(
        np.array(times),
        np.array(ids, dtype=np.int64),
        np.stack(flown_p, axis=1),
        np.stack(flown_v, axis=1),
        cpu,
        sent,
        sent_bytes,
        link.lost,
    )
