"""Simulator node: every vehicle of a scenario in one PyBullet world, the only /clock source.

Subscribes each vehicle's ``/uas_<id>/setpoint`` (l2f_interfaces/FullStateSetpoint; a
setpoint holding a NaN or an infinity is logged, counted, reported on the events topic and
ignored: the vehicle keeps its previous setpoint) and steps a
:class:`l2f_sim.world.FleetWorld`. Every ``1 / odom_rate_hz`` of simulated time it publishes
each vehicle's ``/uas_<id>/odom`` (nav_msgs/Odometry, REP-103/105: ``header.frame_id`` the
ENU world frame ``map``, ``child_frame_id`` ``uas_<id>/base_link``, pose in the world frame,
twist in the child (body, FLU) frame), and every ``1 / clock_rate_hz`` ``/clock``.
Vehicle-vehicle contacts go to ``/l2f/events`` (code ``collision``) and to the log. With
``follow_intended`` (an improvement, off by default) it also reads each vehicle's
``/uas_<id>/intended`` look-ahead and flies a vehicle whose setpoint is a period overdue on
it (:meth:`SimulatorNode.follow_intended`); with ``track_intended`` (an improvement, off by
default) every vehicle flies its newest look-ahead as an onboard trajectory follower would,
its horizontal acceleration ``lateral_lead_s`` ahead (``SimConfig.lateral_lead_s``), and
setpoints act only for a vehicle that has sent no look-ahead.

Why /clock is slower than odometry (10 against 40 Hz by default): every node on
``use_sim_time`` wakes for each /clock message, about 1 ms of Python each; the nodes' timers
run at 10 Hz, which a 10 Hz clock drives exactly (4-UAS case study, one process per node,
4 runs each: 1.36-1.52 cores busy in flight at 10 Hz, 1.47-1.83 at 40 Hz).

Pacing: ``real_time_factor`` simulated seconds per wall second, or 0 for as fast as the rest
of the graph keeps up. With ``lockstep`` the simulator does not advance past a point where a
vehicle's setpoint stream (one message per ``setpoint_period_s`` of simulated time, the
nodes being on ``use_sim_time``) is due and has not arrived, waiting at most
``lockstep_timeout_s`` of wall time; so a run faster than real time sees the same setpoints
as a real-time one. The clock stays at 0 until every vehicle has sent a first setpoint (or
``start_timeout_s`` passes), so that nodes starting at different wall times share t = 0,
and, with ``wait_plans_held``, until that many nodes of every vehicle have reported on
``/l2f/ready`` that they hold their plan (:mod:`l2f_core.ros.readiness`).
"""

from __future__ import annotations

import json
import time

import numpy as np
from builtin_interfaces.msg import Time
from l2f_interfaces.msg import Event, FullStateSetpoint, LookAhead
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from l2f_core.ros.executors import make_executor, spin_once_or_end
from l2f_core.ros.node_main import run_node
from l2f_core.ros.parameters import ParameterBinding
from l2f_core.ros.polling import PolledGroup, take_all
from l2f_core.ros.qos import EVENTS_QOS, LATCHED_QOS, STATE_QOS
from l2f_core.ros.readiness import (
    PLAN_HELD,
    READY_READER_QOS,
    READY_TOPIC,
    RECORDER_MATCHES_TOPIC,
    RECORDING_MATCHED,
)
from l2f_deconflict.nodes.conversions import lookahead_to_data
from l2f_sim.config import ForceModel, SetpointHold, SimConfig
from l2f_sim.nodes.bag_recorder import RECORDED_PREFIXES, RECORDER_NODE_NAME
from l2f_sim.nodes.odometry_cdr import OdometryPacker
from l2f_sim.nodes.simulator_parameters import SIMULATOR_PARAMETERS
from l2f_sim.rotations import quat_to_matrix
from l2f_sim.trajectory import ZohTrajectory
from l2f_sim.world import FleetWorld

NS = 1_000_000_000

LOCKSTEP_POLL_S = 0.001
"""How often a lockstep that waits for a due setpoint looks for it [s, wall]."""

CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT
)
"""/clock as rclcpp's ClockQoS: newest sample only (what rclpy's time source subscribes)."""


def ns_to_time(ns: int) -> Time:
    """Integer nanoseconds -> builtin_interfaces/Time."""
    return Time(sec=int(ns // NS), nanosec=int(ns % NS))


def setpoint_arrays(msg: FullStateSetpoint) -> np.ndarray:
    """(10,) ``[p (3) m, v (3) m/s, a (3) m/s^2, yaw rad]`` of a setpoint (may hold NaN)."""
    p, v, a = msg.position, msg.velocity, msg.acceleration
    return np.array([p.x, p.y, p.z, v.x, v.y, v.z, a.x, a.y, a.z, msg.yaw], dtype=float)


class SimulatorNode(Node):
    """All vehicles of a scenario; publishes /clock, odometry and collision events."""

    def __init__(self, context=None, parameter_overrides=None) -> None:
        super().__init__("simulator", context=context, parameter_overrides=parameter_overrides)
        values = ParameterBinding(self, SIMULATOR_PARAMETERS).values
        ids = values["vehicle_ids"]
        flat = np.asarray(values["initial_positions"], dtype=float)
        yaws = list(values["initial_yaws"])
        physics_hz = values["physics_hz"]
        control_hz = values["control_hz"]
        odom_hz = values["odom_rate_hz"]
        clock_hz = values["clock_rate_hz"]
        self._rtf = values["real_time_factor"]
        self._lockstep = values["lockstep"]
        period = values["setpoint_period_s"]
        self._lock_timeout = values["lockstep_timeout_s"]
        self._start_timeout = values["start_timeout_s"]
        self._duration_ns = int(round(NS * values["duration_s"]))
        self._frame = values["frame_id"]
        events_topic = values["events_topic"]
        hold = values["setpoint_hold"]
        self._follow = values["follow_intended"]
        self._track = values["track_intended"]
        lead = values["lateral_lead_s"]
        force = values["force_model"]
        jerk = values["estimate_jerk"]
        self._run_info = values["run_info"]
        self._wait_subs = values["wait_for_recorder"]
        self._wait_service = values["wait_for_service"]
        self._plan_subscribers = values["wait_plan_subscribers"]
        self._plans_held = values["wait_plans_held"]
        self._grace = values["start_grace_s"]
        if not ids or min(ids) <= 0 or len(set(ids)) != len(ids):
            raise ValueError(f"parameter vehicle_ids must be distinct ids > 0, got {ids}")
        if flat.size != 3 * len(ids):
            raise ValueError(
                f"parameter initial_positions must hold {3 * len(ids)} numbers "
                f"(x y z of {len(ids)} vehicles), got {flat.size}"
            )
        if len(yaws) == 1 and len(ids) > 1:
            yaws = yaws * len(ids)
        if len(yaws) != len(ids):
            raise ValueError(f"parameter initial_yaws must hold 1 or {len(ids)} values")
        if physics_hz % odom_hz:
            raise ValueError(
                f"parameter odom_rate_hz {odom_hz} must divide physics_hz {physics_hz}"
            )
        if clock_hz <= 0 or odom_hz % clock_hz:
            raise ValueError(
                f"parameter clock_rate_hz {clock_hz} must be > 0 and divide odom_rate_hz {odom_hz}"
            )
        try:
            config = SimConfig(
                physics_hz=physics_hz,
                control_hz=control_hz,
                force_model=ForceModel(force),
                setpoint_hold=SetpointHold(hold),
                estimate_jerk=jerk,
                lateral_lead_s=None if lead < 0.0 else lead,
            )
        except ValueError as exc:
            raise ValueError(f"simulator parameters: {exc}") from None
        self.world = FleetWorld(
            flat.reshape(-1, 3),
            vehicle_ids=ids,
            initial_yaws=np.asarray(yaws, dtype=float),
            config=config,
        )
        self.vehicle_ids = tuple(ids)
        self._tick_ns = NS // odom_hz
        self._clock_every = odom_hz // clock_hz  # odometry ticks per /clock message
        self._ticks = 0
        self._tick_s = 1.0 / odom_hz
        self._period_ns = int(round(period * NS))
        self._t_ns = 0
        n = len(ids)
        self._heard = np.zeros(n, dtype=bool)  # a vehicle's stream has started
        self._stalled = np.zeros(n, dtype=bool)  # it missed a due setpoint: not waited for
        self._arrival_ns = np.full(n, -(2**62), dtype=np.int64)  # sim time of last arrival
        self.rejected = np.zeros(n, dtype=np.int64)
        self.received = np.zeros(n, dtype=np.int64)
        self.followed = np.zeros(n, dtype=np.int64)  # odometry periods flown on the intended
        self._intended: list = [None] * n  # newest intended look-ahead (ZohTrajectory)
        self.late_steps = 0
        self.collisions: list = []
        self.finished = False
        self.started = False

        self._clock_pub = self.create_publisher(Clock, "/clock", CLOCK_QOS)
        self._events = self.create_publisher(Event, events_topic, EVENTS_QOS)
        self._odom = [self.create_publisher(Odometry, f"/uas_{i}/odom", STATE_QOS) for i in ids]
        self._odom_packers = [OdometryPacker(self._frame, f"uas_{i}/base_link") for i in ids]
        # Taken where they act, at the steps (take_setpoints), not by the executor.
        polled = PolledGroup()
        self._subs = self._per_vehicle(FullStateSetpoint, "setpoint", self._on_setpoint, polled)
        self._intended_subs = (
            self._per_vehicle(LookAhead, "intended", self._on_intended, polled)
            if self._follow or self._track
            else []
        )
        self._holding: dict[int, set[str]] = {i: set() for i in ids}  # uas -> nodes with plan
        self._recorder_matches: dict[str, int] = {}  # recorded topic -> matched publishers
        if self._plans_held:
            self.create_subscription(Event, READY_TOPIC, self._on_ready, READY_READER_QOS)
        if self._wait_subs:
            self.create_subscription(
                Event, RECORDER_MATCHES_TOPIC, self._on_recorder_matches, LATCHED_QOS
            )
        self.get_logger().info(
            f"{n} vehicles {list(ids)}, physics {physics_hz} Hz, control {control_hz} Hz, "
            f"odom {odom_hz} Hz, /clock {clock_hz} Hz, real-time factor {self._rtf or 'max'}, "
            f"lockstep {self._lockstep}, setpoint hold {hold}, follow intended {self._follow}, "
            f"track intended {self._track} (lead {self.world.lateral_lead_s:.3f} s)"
        )

    # --- inputs -------------------------------------------------------------------------
    def _per_vehicle(self, msg_type, name: str, handler, group) -> list:
        """One subscription per vehicle to ``/uas_<id>/<name>``: ``handler(index, msg)``."""
        return [
            self.create_subscription(
                msg_type,
                f"/uas_{i}/{name}",
                lambda m, k=k: handler(k, m),
                STATE_QOS,
                callback_group=group,
            )
            for k, i in enumerate(self.vehicle_ids)
        ]

    def _on_ready(self, msg: Event) -> None:
        if msg.code == PLAN_HELD and msg.uas_id in self._holding:
            self._holding[msg.uas_id].add(msg.detail)

    def _on_recorder_matches(self, msg: Event) -> None:
        if msg.code == RECORDING_MATCHED:
            try:
                matches = json.loads(msg.detail)
                self._recorder_matches = {str(k): int(v) for k, v in matches.items()}
            except (ValueError, TypeError, AttributeError, OverflowError) as exc:  # 1e400: inf
                self.get_logger().warning(f"recorder report ignored: {msg.detail!r}: {exc}")

    def _on_setpoint(self, k: int, msg: FullStateSetpoint) -> None:
        self._heard[k] = True
        self._stalled[k] = False
        self._arrival_ns[k] = self._t_ns
        self.received[k] += 1
        row = setpoint_arrays(msg)
        if not np.all(np.isfinite(row)):
            self.rejected[k] += 1
            uas = self.vehicle_ids[k]
            text = (
                f"uas {uas}: non-finite setpoint ignored (#{self.rejected[k]}), "
                f"holding the previous one: {row.tolist()}"
            )
            if self.rejected[k] <= 3 or self.rejected[k] % 50 == 0:
                self.get_logger().warning(text)
            self._event(Event.LEVEL_WARN, "bad_input", text, uas=uas, value=self.rejected[k])
            return
        if self._track and self._intended[k] is not None:
            return  # the vehicle flies its look-ahead, which this setpoint was taken from
        self.world.set_setpoints(
            row[None, 0:3], row[None, 3:6], row[None, 6:9], row[None, 9], vehicles=[k]
        )

    def _on_intended(self, k: int, msg: LookAhead) -> None:
        uas = self.vehicle_ids[k]
        try:
            la = lookahead_to_data(msg, f"/uas_{uas}/intended")
        except ValueError as exc:
            self._event(Event.LEVEL_WARN, "bad_input", f"intended rejected: {exc}", uas=uas)
            return
        if la.uas_id != uas:
            text = f"intended look-ahead of uas {la.uas_id} on the topic of uas {uas}: ignored"
            self._event(Event.LEVEL_WARN, "bad_input", text, uas=uas)
            return
        self._intended[k] = ZohTrajectory(la.t0, la.dt, la.states)
        if self._track:
            self.world.set_trajectory(k, self._intended[k])

    def follow_intended(self) -> None:
        """Vehicles fly their intended look-ahead (step): all, or those a period late.

        With ``track_intended`` every vehicle that has one; with ``follow_intended`` those
        a period without a setpoint, until one comes.

        A host that stalls (every low UAS of a 24-UAS circle swap starts its exchange in
        the first second) leaves its vehicles on their last setpoint for several periods,
        whose hold flies the acceleration of a trajectory already revised: 0.36-0.53 m off
        it, and δ lost, in a run paced at 0.2 of real time. The look-ahead
        the vehicle's CA-MPC node sends with each setpoint covers the next N steps, as a
        trajectory uploaded to an onboard follower would. Tracking it at every control
        tick, with the horizontal acceleration previewed by the attitude loop's lag, also
        removes most of the tracking error of a 10 Hz setpoint stream (figures in
        ``scenarios/README.md``, ``track_intended``).
        """
        for k, sub in enumerate(self._intended_subs):
            for msg, _ in take_all(sub):
                self._on_intended(k, msg)
        if self._track:
            self.followed += self.world.following
            return
        overdue = self._heard & (self._arrival_ns <= self._t_ns - self._period_ns)
        for k in np.flatnonzero(overdue):
            if self._intended[k] is not None:
                self.world.set_trajectory(int(k), self._intended[k])
                self.followed[k] += 1

    def take_setpoints(self) -> None:
        """Apply the setpoints waiting in their readers (:meth:`step` does it first).

        The setpoint subscriptions are polled (:mod:`l2f_core.ros.polling`): an
        executor woken by each (160 a second at 16 UAS) rebuilt its wait set over all
        this node's entities, about 0.1 of a core at 16 UAS.
        """
        for k, sub in enumerate(self._subs):
            for msg, _ in take_all(sub):
                self._on_setpoint(k, msg)

    # --- outputs ------------------------------------------------------------------------
    def _event(
        self,
        level: int,
        code: str,
        detail: str,
        uas: int = 0,
        peer: int = 0,
        value: float = 0.0,
        stamp_ns: int | None = None,
    ) -> None:
        msg = Event(
            uas_id=int(uas),
            peer_id=int(peer),
            level=level,
            code=code,
            detail=detail,
            value=float(value),
        )
        msg.header.stamp = ns_to_time(self._t_ns if stamp_ns is None else stamp_ns)
        msg.header.frame_id = self._frame
        self._events.publish(msg)

    def publish_state(self, clock: bool = True) -> None:
        """Every vehicle's odometry at the current simulated time, and /clock if ``clock``."""
        stamp = ns_to_time(self._t_ns)
        if clock:
            self._clock_pub.publish(Clock(clock=stamp))
        st = self.world.state()
        rot = quat_to_matrix(st.quaternions_xyzw)
        v_body = np.einsum("nji,nj->ni", rot, st.velocities)  # R^T v: REP-105 child frame
        for k, packer in enumerate(self._odom_packers):
            self._odom[k].publish(
                packer.pack(
                    stamp.sec,
                    stamp.nanosec,
                    st.positions[k],
                    st.quaternions_xyzw[k],
                    v_body[k],
                    st.body_rates[k],
                )
            )

    # --- stepping -----------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """Simulated time [s]."""
        return self._t_ns / NS

    def waiting_for(self) -> list[int]:
        """Ids of the vehicles whose setpoint is due now and has not arrived (lockstep)."""
        if not self._lockstep:
            return []
        due = self._heard & ~self._stalled & (self._arrival_ns <= self._t_ns - self._period_ns)
        return [self.vehicle_ids[k] for k in np.flatnonzero(due)]

    def step(self) -> None:
        """Take the setpoints that came, step one odometry period, publish state, collisions."""
        self.take_setpoints()
        if self._intended_subs:
            self.follow_intended()
        result = self.world.step(self._tick_s)
        self._t_ns += self._tick_ns
        self._ticks += 1
        self.publish_state(clock=self._ticks % self._clock_every == 0)
        for c in result.collisions:
            self.collisions.append(c)
            text = (
                f"collision: uas {c.vehicle_a} at {np.round(c.position_a, 3).tolist()} and "
                f"uas {c.vehicle_b} at {np.round(c.position_b, 3).tolist()}, penetration "
                f"{1e3 * c.penetration:.1f} mm, t={c.time_s:.3f} s"
            )
            self.get_logger().error(text)
            self._event(
                Event.LEVEL_ERROR,
                "collision",
                text,
                uas=c.vehicle_a,
                peer=c.vehicle_b,
                value=c.penetration,
                stamp_ns=int(round(c.time_s * NS)),
            )
        if self._duration_ns and self._t_ns >= self._duration_ns:
            self._finish()

    def _finish(self) -> None:
        self.finished = True
        wall = time.monotonic() - self._wall0 if self.started else 0.0
        summary = {
            "sim_time_s": self.time_s,
            "wall_time_s": wall,
            "real_time_factor": self.time_s / wall if wall > 0 else None,
            "collisions": len(self.collisions),
            "late_steps": self.late_steps,
            "rejected_setpoints": dict(zip(map(str, self.vehicle_ids), self.rejected.tolist())),
            "received_setpoints": dict(zip(map(str, self.vehicle_ids), self.received.tolist())),
            "followed_intended": dict(zip(map(str, self.vehicle_ids), self.followed.tolist())),
        }
        self._event(Event.LEVEL_INFO, "sim_finished", json.dumps(summary), value=self.time_s)
        self.get_logger().info(f"finished: {json.dumps(summary)}")

    def _streams_ready(self, published_since: dict[int, float]) -> bool:
        """Every vehicle sent a setpoint, or has setpoint and plan publishers for a while.

        The second case covers setpoint sources (a CA-MPC node) that publish only on their
        timer, which cannot fire while the clock is held at 0.
        """
        now = time.monotonic()
        ready = True
        for k, uas in enumerate(self.vehicle_ids):
            if self._heard[k]:
                continue
            if (
                self.count_publishers(f"/uas_{uas}/setpoint") > 0
                and self.count_publishers(f"/uas_{uas}/plan") > 0
            ):
                published_since.setdefault(k, now)
                if now - published_since[k] >= self._grace:
                    continue
            else:
                published_since.pop(k, None)
            ready = False
        return ready

    def _recorder_ready(self) -> bool:
        if not self._wait_subs:
            return True
        if self._events.get_subscription_count() == 0:
            return False
        # The recorder subscribes to the topics it discovers once a second: read the events
        # topic, it could still miss this node's first second of odometry (a CI run's bag
        # began at 1.0 s). Wait until it reads them too, matched.
        for pub in (*self._odom, self._clock_pub):
            infos = self.get_subscriptions_info_by_topic(pub.topic_name)
            if pub.get_subscription_count() < len(infos) or not any(
                i.node_name == RECORDER_NODE_NAME for i in infos
            ):
                return False
        # The fleet's topics too (look-aheads, setpoints, intended trajectories, exchanges):
        # their publishers exist before t = 0, and their first messages are the flight's
        # first conflicts. Only the recorder knows its matches with their writers: its
        # report must count every publisher this node sees.
        own = {pub.topic_name for pub in (*self._odom, self._clock_pub)}
        for topic, _ in self.get_topic_names_and_types():
            if topic in own or not topic.startswith(RECORDED_PREFIXES):
                continue
            if self._recorder_matches.get(topic, 0) < self.count_publishers(topic):
                return False
        return True

    def _plans_ready(self) -> bool:
        # Discovery between a planner and its UAS' nodes can take seconds on a loaded
        # machine; a broadcast node that got its plan at 1.9 s missed the head-on.
        return all(
            self.count_subscribers(f"/uas_{uas}/plan") >= self._plan_subscribers
            for uas in self.vehicle_ids
        )

    def _plans_held_ready(self) -> bool:
        return all(len(nodes) >= self._plans_held for nodes in self._holding.values())

    def _service_ready(self) -> bool:
        if not self._wait_service:
            return True
        # A server, not a client: the graph lists a service for its clients too.
        return self.count_services(self._wait_service) > 0

    def run(self, executor) -> None:
        """Wait for the setpoint streams, then step until ``duration_s`` (or shutdown)."""
        ok = self.context.ok
        t_wait = time.monotonic()
        last_pub = 0.0
        published_since: dict[int, float] = {}
        while ok() and not (
            self._streams_ready(published_since)
            and self._recorder_ready()
            and self._service_ready()
            and self._plans_ready()
            and self._plans_held_ready()
        ):
            if time.monotonic() - last_pub > 0.1:  # keep t = 0 visible to late joiners
                self.publish_state()
                last_pub = time.monotonic()
            if self._start_timeout > 0 and time.monotonic() - t_wait > self._start_timeout:
                missing = [i for i, h in zip(self.vehicle_ids, self._heard) if not h]
                self.get_logger().warning(
                    f"starting without setpoints from uas {missing} "
                    f"(recorder ready: {self._recorder_ready()}, service "
                    f"{self._wait_service or '-'} ready: {self._service_ready()}, plans "
                    f"subscribed: {self._plans_ready()}, plans held: "
                    f"{ {u: len(n) for u, n in self._holding.items()} })"
                )
                break
            if self._start_timeout <= 0:
                break
            if not spin_once_or_end(executor, 0.05, self.context):  # the ready reports
                return
            self.take_setpoints()
        self.started = True
        streaming = [i for i, h in zip(self.vehicle_ids, self._heard) if h]
        # From now on every stream is due one period after t = 0 (a late one is skipped
        # once it misses a period, until it sends).
        self._arrival_ns[~self._heard] = 0
        self._heard[:] = True
        self._wall0 = time.monotonic()
        self._event(Event.LEVEL_INFO, "sim_started", self._run_info or "{}")
        self.get_logger().info(
            f"clock started after {time.monotonic() - t_wait:.2f} s; first setpoints from "
            f"uas {streaming}"
        )
        while ok() and not self.finished:
            self.take_setpoints()
            waiting = self.waiting_for()
            if waiting:
                deadline = time.monotonic() + self._lock_timeout
                while waiting and ok() and time.monotonic() < deadline:
                    time.sleep(max(0.0, min(LOCKSTEP_POLL_S, deadline - time.monotonic())))
                    self.take_setpoints()
                    waiting = self.waiting_for()
                if waiting:
                    self.late_steps += 1
                    idx = [self.vehicle_ids.index(i) for i in waiting]
                    self._stalled[idx] = True
                    self.get_logger().warning(
                        f"t={self.time_s:.3f} s: no setpoint from uas {waiting} within "
                        f"{self._lock_timeout} s; stepping on (they hold their setpoints)"
                    )
            if self._rtf > 0.0:
                target = self._wall0 + (self._t_ns + self._tick_ns) / NS / self._rtf
                time.sleep(max(0.0, target - time.monotonic()))
            if not spin_once_or_end(executor, 0.0, self.context):  # parameter services
                return
            self.step()

    def destroy_node(self) -> None:
        """Release the PyBullet world with the node."""
        self.world.close()
        super().destroy_node()


def _run(node: SimulatorNode) -> None:
    executor = make_executor()
    executor.add_node(node)
    node.run(executor)
    if node.finished:  # give subscribers the last messages before the node goes
        end = time.monotonic() + 0.3
        while time.monotonic() < end and spin_once_or_end(executor, 0.05, node.context):
            pass


def main(args=None) -> None:
    """Run the simulator until ``duration_s`` or shutdown."""
    run_node(SimulatorNode, args, spin=_run)


if __name__ == "__main__":
    main()
