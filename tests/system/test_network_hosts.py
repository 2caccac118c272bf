"""The fleet across network hosts: each vehicle's nodes in a network namespace of their own.

On a vehicle each UAS runs its nodes on its own computer and hears the others over a
network, not through this machine's shared memory. Here the simulator, the service and the
recorder share one namespace (the ground), each UAS' ``uas_host`` has one of its own, all
joined by veth pairs to one bridge (10.77.0.0/24, inside the namespaces only), and every
process is made to use UDP (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``: shared memory would
bypass the links), with discovery over the subnet by multicast, or, on links without
multicast (many radio links drop it), through ``ROS_STATIC_PEERS`` alone. A partition
between the two vehicles (``bridge link set ... isolated on``: the vehicles' ports can no
longer reach each other, the ground still reaches both) then behaves as a lost radio link:
each UAS' look-ahead of the other expires after its validity, events in the bag, and the
revisions adopted before keep the pair apart.

Needs root (network namespaces); skipped otherwise.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from dataclasses import replace
from pathlib import Path

import pytest

pytestmark = [pytest.mark.system, pytest.mark.slow]


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


class NetworkHosts:
    """Network namespaces ``<tag><name>`` on one bridge; 10.77.0.<i+1>/24 each.

    ``multicast`` False: the hosts' interfaces send no multicast (unicast discovery only).
    """

    def __init__(self, tag: str, names: list[str], multicast: bool = True) -> None:
        self.names = list(names)
        self.multicast = multicast
        self.bridge = f"{tag}br"
        self.namespaces = {n: f"{tag}{n}" for n in names}
        self._tag = tag
        self._made: list[str] = []
        try:
            self._build()
        except BaseException:
            self.close()
            raise

    def _build(self) -> None:
        _ip("netns", "add", self.bridge)
        self._made.append(self.bridge)
        br = ("-n", self.bridge)
        _ip(*br, "link", "set", "lo", "up")
        _ip(*br, "link", "add", "br0", "type", "bridge")
        _ip(*br, "link", "set", "br0", "up")
        for i, name in enumerate(self.names):
            ns, host_if, port = self.namespaces[name], f"{self._tag}h{i}", self.port(name)
            _ip("netns", "add", ns)
            self._made.append(ns)
            _ip("link", "add", host_if, "type", "veth", "peer", "name", port)
            _ip("link", "set", host_if, "netns", ns, "name", "eth0")
            _ip("link", "set", port, "netns", self.bridge)
            _ip(*br, "link", "set", port, "master", "br0")
            _ip(*br, "link", "set", port, "up")
            h = ("-n", ns)
            _ip(*h, "link", "set", "lo", "up")
            _ip(*h, "addr", "add", f"10.77.0.{i + 1}/24", "dev", "eth0")
            _ip(*h, "link", "set", "eth0", "up", "multicast", "on" if self.multicast else "off")
            if self.multicast:
                _ip(*h, "route", "add", "224.0.0.0/4", "dev", "eth0")  # SPDP discovery

    @property
    def addresses(self) -> list[str]:
        """Every host's address, in the order of ``names``."""
        return [f"10.77.0.{i + 1}" for i in range(len(self.names))]

    def port(self, name: str) -> str:
        """The bridge port of host ``name``."""
        return f"{self._tag}p{self.names.index(name)}"

    def prefix(self, name: str) -> tuple[str, ...]:
        """Argv prefix that runs a command on host ``name``."""
        return ("ip", "netns", "exec", self.namespaces[name])

    def isolate(self, names: list[str]) -> None:
        """Cut ``names`` off from each other; each still reaches the hosts not listed."""
        for name in names:
            subprocess.run(
                ["ip", "netns", "exec", self.bridge, "bridge", "link", "set", "dev"]
                + [self.port(name), "isolated", "on"],
                check=True,
                capture_output=True,
            )

    def close(self) -> None:
        """Delete every namespace made (their veth ends go with them)."""
        for ns in reversed(self._made):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        self._made.clear()


@pytest.fixture(params=["multicast", "static_peers"])
def hosts(request):
    """The ground and two vehicles; discovery by multicast or by static peers only."""
    if os.geteuid() != 0 or not (shutil.which("ip") and shutil.which("bridge")):
        pytest.skip("network namespaces need root and iproute2 (ip, bridge)")
    tag = f"l2f{os.getpid() % 10000}"
    try:
        made = NetworkHosts(tag, ["gnd", "u1", "u2"], multicast=request.param == "multicast")
    except subprocess.CalledProcessError as exc:
        pytest.skip(f"cannot build network namespaces here: {exc.stderr.strip()}")
    try:
        # ip netns exec mounts a sysfs of its own: refused in some containers.
        probe = subprocess.run([*made.prefix("u1"), "true"], capture_output=True, text=True)
        if probe.returncode != 0:
            pytest.skip(f"cannot run in a network namespace here: {probe.stderr.strip()}")
        yield made
    finally:
        made.close()


def _wait_for_line(path: Path, text: str, proc, timeout_s: float) -> float:
    """time.monotonic() when ``text`` appears in the log ``path``; fail on exit or timeout."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists() and text in path.read_text(errors="replace"):
            return time.monotonic()
        if proc.poll() is not None:
            break
        time.sleep(0.02)
    pytest.fail(f"{text!r} not in {path.name}: {path.read_text(errors='replace')[-2000:]}")


def test_vehicles_on_their_own_hosts_resolve_over_udp_and_survive_a_partition(
    tmp_path, ros_env, hosts
):
    from l2f_sim.analysis import analyze_bag
    from l2f_sim.bag import l2f_typestore, read_bag
    from l2f_sim.fleet import CA_MPC, executable_installed
    from l2f_sim.launcher import NodeSpec, ProcessGroup
    from l2f_sim.scenario import load_scenario
    from l2f_sim.sim_cli import plan_scenario, run_duration, run_info_of, run_node_specs

    if not executable_installed(*CA_MPC):
        pytest.skip("l2f_deconflict's ca_mpc_node is not installed")
    out = tmp_path / "run"
    out.mkdir()
    sc = load_scenario("headon_2uas")
    policy = sc.deconfliction.policy
    duration = run_duration(sc, plan_scenario(sc, out))
    specs = run_node_specs(
        sc,
        out,
        duration,
        1.0,
        True,
        policy,
        sc.deconfliction.ca_mpc_parameters(),
        run_info_of(sc, out, True, policy),
        compose=True,  # one uas_host per UAS: the vehicle's computer
        visualization=False,
    )
    specs.append(
        NodeSpec(
            "l2f_sim", "bag_recorder", "", {"bag_path": str(out / "bag"), "use_sim_time": True}
        )
    )
    host_of = {"/uas_1": "u1", "/uas_2": "u2"}
    placed = [replace(s, prefix=hosts.prefix(host_of.get(s.namespace, "gnd"))) for s in specs]
    env = dict(ros_env)
    env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"
    if hosts.multicast:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
    else:  # a host's own processes still meet on its loopback
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        env["ROS_STATIC_PEERS"] = ";".join(hosts.addresses)
    logs = out / "logs"
    with ProcessGroup(env, logs) as group:
        procs = [group.start(s) for s in placed]
        simulator = procs[0]
        started = _wait_for_line(logs / "simulator.log", "clock started", simulator, 90.0)
        # The head-on is resolved in the first cycles; then the vehicles lose each other.
        time.sleep(max(0.0, started + 1.0 - time.monotonic()))
        hosts.isolate(["u1", "u2"])
        cut_at = time.monotonic() - started
        simulator.wait(timeout=60.0)
        assert group.check(required_only=True) == [("simulator", 0)], group.check()
    assert simulator.returncode == 0
    log = (logs / "simulator.log").read_text()
    assert "starting without" not in log, log  # every stream and the recorder were ready

    m = analyze_bag(out / "bag", typestore=l2f_typestore())
    # Resolved across the link: UAS 1 (low) adopted, UAS 2 noted the adoption it was sent.
    events = [r.msg for r in read_bag(out / "bag", l2f_typestore(), ["/l2f/events"])]
    by = {(e.uas_id, e.code) for e in events}
    assert (1, "resolved") in by and (2, "adoption_noted") in by, sorted(by)
    # The partition: each UAS' look-ahead of the other expired once, after the cut.
    expired = [e for e in events if e.code == "peer_expired"]
    assert sorted((e.uas_id, e.peer_id) for e in expired) == [(1, 2), (2, 1)], expired
    assert all(e.header.stamp.sec + 1e-9 * e.header.stamp.nanosec > cut_at - 0.5 for e in expired)
    # The ground heard both vehicles the whole flight (its links were not cut) ...
    assert all(n >= 55 for n in m.lookahead_counts.values()), m.lookahead_counts
    # ... and the pair stayed apart.
    assert m.min_separation_m >= sc.delta, m.pairs
    assert not m.collisions
