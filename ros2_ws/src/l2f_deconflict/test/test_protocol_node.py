"""The CA-MPC node in process under simulated time, and the protocol's message conversions."""

from __future__ import annotations

import os

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("l2f_interfaces")

from builtin_interfaces.msg import Time  # noqa: E402
from l2f_interfaces.msg import (  # noqa: E402
    Event,
    FullStateSetpoint,
    LookAhead,
    MissionPlan,
    ResolutionOutcome,
    ResolutionProposal,
)
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from l2f_core.min_jerk import rest_to_rest  # noqa: E402
from l2f_core.ros.qos import (  # noqa: E402
    LATCHED_QOS,
    LOOKAHEAD_QOS,
    PROTOCOL_QOS,
    STATE_QOS,
)
from l2f_deconflict.nodes.ca_mpc_node import CaMpcNode  # noqa: E402
from l2f_deconflict.nodes.conversions import (  # noqa: E402
    array_to_flat,
    array_to_points,
    array_to_vectors,
    data_to_lookahead,
    lookahead_to_data,
    make_lookahead,
    msg_to_outcome,
    msg_to_proposal,
    outcome_to_msg,
    proposal_to_msg,
    seconds_to_time,
    time_to_seconds,
)
from l2f_deconflict.protocol import (  # noqa: E402
    Outcome,
    OutcomeCode,
    ProtocolAgent,
    ProtocolConfig,
    on_grid,
)

DT = 0.1


def _pair_agents():
    p1, v1 = rest_to_rest([0.0, 0.0, 1.0], [2.0, 0.02, 1.0], 6.0, DT)
    p2, v2 = rest_to_rest([2.0, 0.0, 1.0], [0.0, -0.02, 1.0], 6.0, DT)
    a = {u: ProtocolAgent(ProtocolConfig(uas_id=u, priority=u), epoch=u) for u in (1, 2)}
    a[1].set_plan(3.037, DT, np.hstack([p1, v1]), 0.06)
    a[2].set_plan(3.371, DT, np.hstack([p2, v2]), 0.07)
    return a


def test_proposal_and_outcome_survive_the_message_round_trip():
    agents = _pair_agents()
    now = 5.63
    for u, v in ((1, 2), (2, 1)):
        agents[u].on_lookahead(agents[v].lookahead(now), now)
    req = agents[1].conflict_request(now)
    prop = agents[1].begin_exchange(req, None, "", now, "test").proposals[0]
    stamp = seconds_to_time(now)
    back = msg_to_proposal(proposal_to_msg(prop, "map", stamp))
    assert back.exchange_id == prop.exchange_id and back.apply_at == pytest.approx(prop.apply_at)
    np.testing.assert_array_equal(back.decisions, prop.decisions)
    # On the wire trajectories are float32 (one Ethernet frame for a plan's look-ahead).
    np.testing.assert_array_equal(back.revised.states, _f32(prop.revised.states))
    np.testing.assert_array_equal(back.revised.tube_centers, _f32(prop.revised.tube_centers))
    assert not back.adopted  # an adoption notice (adopt_when_clear) keeps its flag:
    notice = dataclass_replace(prop, adopted=True)
    assert msg_to_proposal(proposal_to_msg(notice, "map", stamp)).adopted
    out = agents[2].on_proposal(back, now + 0.01).outcomes[0]
    out_back = msg_to_outcome(outcome_to_msg(out, "map", stamp))
    assert out_back.outcome is out.outcome and out_back.exchange_id == out.exchange_id
    np.testing.assert_array_equal(out_back.revised.states, _f32(out.revised.states))
    assert len(agents[1].on_outcome(out_back, now + 0.02).adoptions) == 1
    # A REJECTED outcome carries the high's look-ahead or none; a NaN in a look-ahead
    # names its field.
    rej = dataclass_replace(out, outcome=OutcomeCode.REJECTED, revised=None)
    assert msg_to_outcome(outcome_to_msg(rej, "map", stamp)).revised is None
    rej = dataclass_replace(out, outcome=OutcomeCode.REJECTED)
    back_rej = msg_to_outcome(outcome_to_msg(rej, "map", stamp))
    np.testing.assert_array_equal(back_rej.revised.states, _f32(out.revised.states))
    bad = data_to_lookahead(prop.revised, "map", stamp)
    bad.positions[4 * 3 + 2] = float("nan")  # step 4, z (flat row-major)
    with pytest.raises(ValueError, match=r"revised.positions\[4\]"):
        lookahead_to_data(bad, "revised")
    short = data_to_lookahead(prop.revised, "map", stamp)
    short.velocities = short.velocities[:-1]  # not 3 values per step
    with pytest.raises(ValueError, match=r"revised.velocities must hold 3 values per step"):
        lookahead_to_data(short, "revised")
    nobody = data_to_lookahead(prop.revised, "map", stamp)
    nobody.uas_id = 0  # no node has id 0: such a peer is refused, not heard
    with pytest.raises(ValueError, match=r"revised.uas_id must be > 0, got 0"):
        lookahead_to_data(nobody, "revised")
    nan = outcome_to_msg(out, "map", stamp)
    nan.slack = float("nan")
    with pytest.raises(ValueError, match=r"outcome.slack is not a number"):
        msg_to_outcome(nan)


def _f32(a: np.ndarray) -> np.ndarray:
    return np.asarray(a, dtype=np.float32).astype(np.float64)


def test_a_lookahead_sends_only_the_tube_centres_that_differ_and_fits_one_frame():
    agents = _pair_agents()
    now = 5.63
    la = agents[1].lookahead(now)  # its plan: centres = positions
    msg = data_to_lookahead(la, "map", seconds_to_time(now))
    assert len(msg.tube_centers) == 0
    # 1,500-byte Ethernet MTU less IP, UDP and RTPS headers (about 90 bytes)
    assert len(serialize_message(msg)) <= 1400
    np.testing.assert_array_equal(lookahead_to_data(msg).tube_centers, _f32(la.states[:, 0:3]))
    # A revision of steps 5..20: the centres of steps 0..20 go, the rest are the positions.
    revised = la.states.copy()
    revised[5:21, 2] += 0.05
    la2 = dataclass_replace(la, states=revised)
    msg2 = data_to_lookahead(la2, "map", seconds_to_time(now))
    assert len(msg2.tube_centers) == 21 * 3
    back = lookahead_to_data(msg2)
    np.testing.assert_array_equal(back.tube_centers, _f32(la.tube_centers))
    np.testing.assert_array_equal(back.states, _f32(revised))
    too_many = data_to_lookahead(la2, "map", seconds_to_time(now))
    too_many.tube_centers = array_to_flat(np.zeros((42, 3)))
    with pytest.raises(ValueError, match=r"lookahead.tube_centers has 42 steps, positions 41"):
        lookahead_to_data(too_many)


def dataclass_replace(obj, **changes):
    import dataclasses

    return dataclasses.replace(obj, **changes)


def _plan_msg(t0: float) -> MissionPlan:
    p, v = rest_to_rest([0.0, 0.0, 1.0], [2.0, 0.0, 1.0], 4.0, DT)
    msg = MissionPlan(uas_id=1, dt=DT, rho=0.06, satisfied=True)
    msg.t0 = seconds_to_time(t0)
    msg.positions = array_to_points(p)
    msg.velocities = array_to_vectors(v)
    return msg


def _uas_1_node(**params) -> tuple[Context, CaMpcNode]:
    """A fresh context and UAS 1's CA-MPC node in it, with these parameters."""
    context = Context()
    rclpy.init(context=context, domain_id=150 + os.getpid() % 50)
    overrides = [Parameter(k, value=v) for k, v in {"uas_id": 1, **params}.items()]
    return context, CaMpcNode(context=context, namespace="/uas_1", parameter_overrides=overrides)


def test_the_node_declares_exactly_the_parameters_it_lists():
    # PARAMETERS is what a parameter file may set (l2f sim --ca-mpc-params checks keys).
    from l2f_deconflict.nodes.ca_mpc_node import PARAMETERS, RCLPY_PARAMETERS

    context, node = _uas_1_node(decide_onboard=True)
    try:
        declared = set(node.list_parameters([], 0).names) - RCLPY_PARAMETERS
        assert declared == set(PARAMETERS)
    finally:
        node.destroy_node()
        context.try_shutdown()


def _spin_until(executor, seconds: float, until) -> bool:
    """Spin ``executor`` until ``until()`` or ``seconds`` of wall time; whether it came."""
    import time

    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
        if until():
            return True
    return False


def _uas_2_node(context: Context, executor, plan_pub, **params) -> CaMpcNode:
    """UAS 2's CA-MPC node with these parameters, on ``executor``, sent its plan."""
    overrides = [Parameter(k, value=v) for k, v in {"uas_id": 2, **params}.items()]
    node = CaMpcNode(context=context, namespace="/uas_2", parameter_overrides=overrides)
    executor.add_node(node)
    plan = _plan_msg(101.0)
    plan.uas_id = 2
    plan_pub.publish(plan)
    return node


def _peer_lookahead(seq: int, t_sim: float) -> LookAhead:
    """UAS 2 (priority 2) flying at UAS 1's plan along -x, from the step of ``t_sim``."""
    k = int(np.floor(t_sim / DT + 1e-6))
    ts = DT * np.arange(41)
    x = 2.0 - 0.5 * ts
    states = np.column_stack([x, 0.01 + 0 * ts, 1 + 0 * ts, -0.5 + 0 * ts, 0 * ts, 0 * ts])
    return make_lookahead(
        uas_id=2,
        priority=2,
        sequence=seq,
        source=0,
        t0=k * DT,
        dt=DT,
        rho=0.07,
        validity=0.5,
        states=states,
        tube_centers=states[:, 0:3],
        frame_id="map",
        stamp=Time(sec=int(t_sim)),
    )


class _SimTimeRig:
    """UAS 1's CA-MPC node on ``/clock`` with no service (the fallback decides), and a
    probe that drives the clock from 100 s, publishes the plan (t0 101 s) and collects
    events and proposals. The service is absent (never waited for), so one thread
    suffices."""

    def __init__(self, **params) -> None:
        self.context, self.node = _uas_1_node(
            use_sim_time=True, resolve_service="/l2f/no_such_service", **params
        )
        self.probe = Node("probe", context=self.context)
        self._clock = self.probe.create_publisher(Clock, "/clock", 10)
        plan_pub = self.probe.create_publisher(MissionPlan, "/uas_1/plan", LATCHED_QOS)
        self.peer_pub = self.probe.create_publisher(LookAhead, "/l2f/lookahead", LOOKAHEAD_QOS)
        self.events, self.proposals = [], []
        self.probe.create_subscription(Event, "/l2f/events", self.events.append, PROTOCOL_QOS)
        self.probe.create_subscription(
            ResolutionProposal, "/l2f/resolution/proposal", self.proposals.append, PROTOCOL_QOS
        )
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)
        self.t_sim = 100.0
        plan_pub.publish(_plan_msg(t0=101.0))

    def advance(self, seconds: float, until=lambda: False) -> bool:
        """Step the clock by 20 ms (3 spins each) until ``until()`` or ``seconds`` pass."""
        for _ in range(int(round(seconds / 0.02))):
            self.t_sim += 0.02
            self._clock.publish(Clock(clock=seconds_to_time(self.t_sim)))
            for _ in range(3):
                self.executor.spin_once(timeout_sec=0.005)
            if until():
                return True
        return False

    def spin(self, until, rounds: int = 400) -> bool:
        """Spin with the clock held until ``until()`` (False after ``rounds`` spins)."""
        for _ in range(rounds):
            self.executor.spin_once(timeout_sec=0.005)
            if until():
                return True
        return False

    def __enter__(self) -> _SimTimeRig:
        return self

    def __exit__(self, *exc) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        for n in (self.node, self.probe):
            self.executor.remove_node(n)
            n.destroy_node()
        self.context.try_shutdown()


def test_node_follows_sim_time_falls_back_without_service_and_times_out():
    with _SimTimeRig() as rig:
        sps, las = [], []
        rig.probe.create_subscription(FullStateSetpoint, "/uas_1/setpoint", sps.append, STATE_QOS)
        rig.probe.create_subscription(LookAhead, "/uas_1/intended", las.append, STATE_QOS)
        assert rig.advance(20.0, lambda: len(las) >= 3), "no intended look-ahead"
        la = las[-1]
        t0 = la.t0.sec + la.t0.nanosec * 1e-9
        assert 100.0 < t0 < 110.0 and on_grid(t0, DT) is not None  # sim time, on the grid
        sp = sps[-1]
        assert 100.0 < sp.header.stamp.sec + sp.header.stamp.nanosec * 1e-9 < 110.0
        assert abs(sp.position.x) < 1e-3 and sp.position.z == pytest.approx(1.0, abs=1e-3)

        # A higher-priority peer heading at our plan: we yield, the service is missing, the
        # local fallback answers in the same cycle and a proposal goes out.
        seq = [0]

        def send_peer():
            seq[0] += 1
            rig.peer_pub.publish(_peer_lookahead(seq[0], rig.t_sim))
            return bool(rig.proposals) and any(e.code == "proposal_sent" for e in rig.events)

        assert rig.advance(3.0, send_peer), [e.code for e in rig.events]
        prop = rig.proposals[0]
        assert (prop.from_uas, prop.to_uas, prop.policy) == (1, 2, "greedy")
        codes = [e.code for e in rig.events]
        assert "fallback_policy" in codes and "decisions" not in codes
        # Nobody answers: at apply_at the node resolves alone and flies its revision.
        assert rig.advance(1.0, lambda: any(e.code == "exchange_timeout" for e in rig.events))
        apply_at = prop.apply_at.sec + prop.apply_at.nanosec * 1e-9
        assert rig.advance(1.0, lambda: las[-1].source == LookAhead.SOURCE_REVISED)
        assert rig.t_sim >= apply_at


def test_a_node_deciding_onboard_runs_the_lstm_itself_without_the_service():
    # decide_onboard: the node runs the policy (here the shipped LSTM) itself, so with no
    # conflict-resolution service at all it still answers with the LSTM's decisions: no
    # fallback, the proposal names the policy that decided.
    with _SimTimeRig(decide_onboard=True, policy="lstm") as rig:
        seq = [0]

        def send_peer():
            seq[0] += 1
            rig.peer_pub.publish(_peer_lookahead(seq[0], rig.t_sim))
            return bool(rig.proposals)

        assert rig.advance(20.0, send_peer), [e.code for e in rig.events]
        assert (rig.proposals[0].from_uas, rig.proposals[0].policy) == (1, "lstm")
        assert rig.spin(lambda: any(e.code == "decisions" for e in rig.events))
        codes = [e.code for e in rig.events]
        assert "fallback_policy" not in codes
        decided = next(e for e in rig.events if e.code == "decisions")
        assert decided.detail.startswith("policy=lstm ")


def test_a_rejection_with_the_peers_look_ahead_is_retried_at_once_and_timed():
    """The high rejects a stale proposal and sends its current look-ahead: the node
    proposes again on it in the same instant (no cycle waited), and the adoption that
    ends the conflict reports its duration over both exchanges."""
    with _SimTimeRig() as rig:
        outcome_pub = rig.probe.create_publisher(
            ResolutionOutcome, "/l2f/resolution/outcome", PROTOCOL_QOS
        )
        events, props = rig.events, rig.proposals

        def answer(prop, code, seq):
            peer = lookahead_to_data(_peer_lookahead(seq, rig.t_sim))
            at = time_to_seconds(prop.apply_at)
            out = Outcome(2, 1, prop.exchange_id, at, code, 0.0, 0.2, peer)
            outcome_pub.publish(outcome_to_msg(out, "map", seconds_to_time(rig.t_sim)))

        seq = [0]

        def send_peer():  # the clock runs until UAS 1 proposes
            seq[0] += 1
            rig.peer_pub.publish(_peer_lookahead(seq[0], rig.t_sim))
            return bool(props)

        assert rig.advance(10.0, send_peer), [e.code for e in events]
        answer(props[0], OutcomeCode.REJECTED, seq=1000)
        assert rig.spin(lambda: len(props) >= 2), [e.code for e in events]
        retry = props[1]
        assert retry.to_lookahead_sequence == 1000  # built on the look-ahead sent along
        assert time_to_seconds(retry.header.stamp) == pytest.approx(rig.t_sim)  # no cycle later
        answer(retry, OutcomeCode.KEPT_PLAN, seq=1001)
        assert rig.spin(lambda: any(e.code == "conflict_duration" for e in events))
        done = [e for e in events if e.code == "conflict_duration"]
        assert len(done) == 1 and "over 2 exchange(s)" in done[0].detail, done[0].detail
        assert done[0].value > 0.0


def test_a_late_answer_ends_the_fallback_wait_and_a_missing_one_does_not():
    """Several UAS meeting conflicts at once queue at the one server: an answer that
    arrives after ``service_timeout_s`` shows the service busy, not down, so the next
    conflict asks it again; an answer that never comes keeps the fallback for
    ``service_retry_s``."""
    import threading
    import time
    from types import SimpleNamespace

    from l2f_interfaces.srv import ResolveConflict

    context, node = _uas_1_node(
        resolve_service="/l2f/slow_service", service_timeout_s=0.05, service_retry_s=5.0
    )
    delay = {"s": 0.15}

    def answer(request, response):
        time.sleep(delay["s"])
        response.success = True
        response.decisions = [0] * 41
        response.policy = "slow"
        return response

    server = Node("slow_server", context=context)
    server.create_service(ResolveConflict, "/l2f/slow_service", answer)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(server)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    ts = DT * np.arange(41)
    states = np.column_stack([ts, 0 * ts, 1 + 0 * ts, 1 + 0 * ts, 0 * ts, 0 * ts])
    data = lookahead_to_data(
        make_lookahead(
            uas_id=1,
            priority=1,
            sequence=1,
            source=0,
            t0=0.0,
            dt=DT,
            rho=0.1,
            validity=0.5,
            states=states,
            tube_centers=states[:, 0:3],
            frame_id="map",
            stamp=Time(),
        )
    )
    request = SimpleNamespace(low=data, high=data)
    try:
        deadline = time.monotonic() + 10.0
        while not node._client.service_is_ready() and time.monotonic() < deadline:
            time.sleep(0.05)
        decisions, _, why = node._ask_service(request)
        assert decisions is None and "no answer within" in why
        time.sleep(0.4)  # the late answer arrives
        delay["s"] = 0.0
        decisions, policy, why = node._ask_service(request)
        assert policy == "slow" and decisions is not None and decisions.shape == (41,), why
        delay["s"] = 1.5  # quiet for longer than we look
        decisions, _, why = node._ask_service(request)
        assert decisions is None and "no answer within" in why
        time.sleep(0.4)
        decisions, _, why = node._ask_service(request)
        assert decisions is None and "failed recently" in why
    finally:
        executor.shutdown(timeout_sec=3.0)
        spinner.join(timeout=5.0)  # the slow answer is sent before its node goes
        for n in (node, server):
            n.destroy_node()
        context.try_shutdown()


def test_the_plan_held_report_waits_for_the_service_to_be_matched():
    """A CA-MPC node reports its plan held (the simulator's start) only once its service
    client has matched the conflict-resolution server, so that the first conflicts of a
    flight are not decided by the fallback; without a server it reports after
    ``service_wait_s``."""
    import time

    from l2f_interfaces.srv import ResolveConflict

    from l2f_core.ros.readiness import READY_READER_QOS, READY_TOPIC

    with pytest.raises(ValueError, match="service_wait_s must be >= 0, got -1.0"):
        _uas_1_node(service_wait_s=-1.0)
    context, node = _uas_1_node(resolve_service="/l2f/late_service", service_wait_s=60.0)
    probe = Node("probe", context=context)
    reports = []
    probe.create_subscription(Event, READY_TOPIC, reports.append, READY_READER_QOS)
    plans = {u: probe.create_publisher(MissionPlan, f"/uas_{u}/plan", LATCHED_QOS) for u in (1, 2)}
    plans[1].publish(_plan_msg(101.0))
    executor = SingleThreadedExecutor(context=context)
    for n in (node, probe):
        executor.add_node(n)
    server = alone = None

    def spin(seconds: float, until) -> bool:
        return _spin_until(executor, seconds, until)

    try:
        assert not spin(2.0, lambda: reports), "reported before the service was matched"
        server = Node("late_server", context=context)
        server.create_service(ResolveConflict, "/l2f/late_service", lambda _q, r: r)
        assert spin(10.0, lambda: reports), "no report once the service was matched"
        assert node._client.service_is_ready()
        assert [(r.uas_id, r.detail) for r in reports] == [(1, "/uas_1/ca_mpc")]
        # No server at all: the report comes once service_wait_s has passed.
        alone = _uas_2_node(
            context,
            executor,
            plans[2],
            resolve_service="/l2f/no_such_service",
            service_wait_s=1.0,
        )
        t0 = time.monotonic()
        assert spin(15.0, lambda: len(reports) == 2), "no report without a service"
        assert time.monotonic() - t0 >= 1.0 and reports[1].uas_id == 2
        assert not spin(0.5, lambda: len(reports) > 2)  # one report a node
    finally:
        executor.shutdown(timeout_sec=1.0)
        for n in (node, probe, server, alone):
            if n is not None:
                n.destroy_node()
        context.try_shutdown()


def test_the_plan_held_report_waits_for_the_fleets_lookaheads():
    """With ``fleet_size`` the plan-held report (the simulator's start) waits until
    look-aheads of that many UAS have arrived: over lossy links the vehicles would otherwise
    take off before they hear each other (a discovered writer is not enough: it may not have
    matched the reader yet). After ``peer_wait_s`` it reports anyway, with a
    ``peers_missing`` event that says how many it had."""
    import time

    from l2f_core.ros.qos import EVENTS_QOS
    from l2f_core.ros.readiness import READY_READER_QOS, READY_TOPIC

    for bad, message in (
        ({"fleet_size": -1}, "fleet_size must be >= 0, got -1"),
        ({"peer_wait_s": float("nan")}, "peer_wait_s must be >= 0, got nan"),
    ):
        with pytest.raises(ValueError, match=message):
            _uas_1_node(**bad)
    topic = "/l2f/fleet_test_lookahead"
    context, node = _uas_1_node(
        decide_onboard=True, fleet_size=2, peer_wait_s=60.0, lookahead_topic=topic
    )
    probe = Node("probe", context=context)
    reports, events = [], []
    probe.create_subscription(Event, READY_TOPIC, reports.append, READY_READER_QOS)
    probe.create_subscription(Event, "/l2f/events", events.append, EVENTS_QOS)
    plans = {u: probe.create_publisher(MissionPlan, f"/uas_{u}/plan", LATCHED_QOS) for u in (1, 2)}
    plans[1].publish(_plan_msg(101.0))
    executor = SingleThreadedExecutor(context=context)
    for n in (node, probe):
        executor.add_node(n)
    alone = None

    def spin(seconds: float, until) -> bool:
        return _spin_until(executor, seconds, until)

    try:
        peer = probe.create_publisher(LookAhead, topic, LOOKAHEAD_QOS)
        assert spin(10.0, lambda: node.count_publishers(topic) >= 1)  # discovered ...
        assert not spin(2.0, lambda: reports), "reported with no look-ahead heard"
        peer.publish(_peer_lookahead(1, 0.0))  # ... and heard
        assert spin(10.0, lambda: reports), "no report with both UAS heard"
        assert [(r.uas_id, r.detail) for r in reports] == [(1, "/uas_1/ca_mpc")]
        assert not [e for e in events if e.code == "peers_missing"]
        # Three expected, two there: the report comes after peer_wait_s, with the event.
        alone = _uas_2_node(
            context,
            executor,
            plans[2],
            decide_onboard=True,
            fleet_size=3,
            peer_wait_s=1.0,
            lookahead_topic=topic,
        )
        t0 = time.monotonic()
        assert spin(10.0, lambda: alone.count_publishers(topic) >= 1)
        from_1 = _peer_lookahead(2, 0.0)
        from_1.uas_id = 1
        peer.publish(from_1)  # UAS 2 hears UAS 1, not a third
        assert spin(15.0, lambda: len(reports) == 2), "no report after peer_wait_s"
        assert time.monotonic() - t0 >= 1.0 and reports[1].uas_id == 2
        assert spin(5.0, lambda: any(e.code == "peers_missing" for e in events))
        missing = [e for e in events if e.code == "peers_missing"]
        assert [(e.uas_id, e.value) for e in missing] == [(2, 2.0)], missing  # UAS 1 and 2
        assert "2 of 3 UAS" in missing[0].detail
    finally:
        executor.shutdown(timeout_sec=1.0)
        for n in (node, probe, alone):
            if n is not None:
                n.destroy_node()
        context.try_shutdown()


def test_a_look_ahead_that_does_not_deserialise_is_a_bad_input_event():
    # Raw bytes on the shared topic that are no LookAhead: the node reports them on the
    # events topic (peer 0: they name no UAS) and keeps handling what comes after.
    with _SimTimeRig() as rig:
        assert rig.spin(lambda: rig.peer_pub.get_subscription_count() > 0)
        rig.peer_pub.publish(b"\x00\x01\x00\x00" + b"\xff" * 8)

        def bad():
            return [e for e in rig.events if e.code == "bad_input"]

        assert rig.spin(lambda: bad()), [e.code for e in rig.events]
        (event,) = bad()
        assert event.uas_id == 1 and event.peer_id == 0 and event.level == Event.LEVEL_WARN
        assert "undecodable look-ahead dropped (12 bytes)" in event.detail
        rig.peer_pub.publish(_peer_lookahead(1, 100.5))
        assert not rig.spin(lambda: len(bad()) > 1, rounds=50)


def test_a_multi_node_revises_from_look_aheads_alone_and_sends_no_proposal():
    # method multi: a higher-priority peer heading at our plan makes the node revise its
    # intended trajectory in its own cycle; nothing is proposed and no service is asked.
    from l2f_deconflict.nodes.agents import MultiNodeAgent

    with _SimTimeRig(method="multi", separation_margin=0.04, tube_margin=0.02) as rig:
        assert isinstance(rig.node._agent, MultiNodeAgent) and rig.node._client is None
        las = []
        rig.probe.create_subscription(LookAhead, "/uas_1/intended", las.append, STATE_QOS)
        assert rig.advance(20.0, lambda: len(las) >= 3), "no intended look-ahead"
        seq = [0]

        def send_peer():
            seq[0] += 1
            rig.peer_pub.publish(_peer_lookahead(seq[0], rig.t_sim))
            return any(e.code == "resolved" for e in rig.events)

        assert rig.advance(3.0, send_peer), [e.code for e in rig.events]
        # Every multi look-ahead ends at rest: none is the plan's.
        assert las[-1].source == LookAhead.SOURCE_REVISED
        assert np.array_equal(np.asarray(las[-1].velocities[-3:]), np.zeros(3))
        codes = {e.code for e in rig.events}
        assert not rig.proposals
        assert not codes & {"proposal_sent", "fallback_policy", "decisions"}, codes


def test_the_multi_method_takes_its_settings_from_the_node_parameters():
    from l2f_deconflict.multi import MultiConfig
    from l2f_deconflict.nodes.agents import make_agent
    from l2f_deconflict.nodes.ca_mpc_parameters import CA_MPC_PARAMETERS, multi_config
    from l2f_deconflict.protocol import ProtocolAgent

    values = {s.name: s.default for s in CA_MPC_PARAMETERS.specs}
    values.update(uas_id=3, priority=5, horizon_steps=30, multi_neighbours=4, delta=0.2)
    values.update(multi_terminal_margin=0.03, fleet_size=7, multi_lane_changes=False)
    cfg = multi_config(values)
    assert isinstance(cfg, MultiConfig)
    assert (cfg.uas_id, cfg.priority, cfg.horizon, cfg.max_neighbours) == (3, 5, 30, 4)
    assert cfg.delta == 0.2 and cfg.policy == "greedy" and cfg.terminal_margin == 0.03
    assert cfg.fleet_size == 7 and not cfg.lane_changes
    assert isinstance(make_agent(values), ProtocolAgent)  # the default method
    multi = make_agent({**values, "method": "multi"})
    assert multi.config == cfg and multi.conflict_request(0.0) is None
    with pytest.raises(ValueError, match="method must be 'pairwise' or 'multi', got 'orca'"):
        make_agent({**values, "method": "orca"})
