"""A fleet across network hosts on this machine: each vehicle in a network namespace.

On a vehicle each UAS runs its nodes on its own computer and hears the others over a
network, not through this machine's shared memory. :class:`NetworkHosts` builds one
network namespace per host, 10.77.0.<i+1>/24 each, joined either by veth pairs to a
kernel bridge (a partition: :meth:`NetworkHosts.isolate`) or by the TAP interfaces of a
:mod:`l2f_sim.radio_links` switch, which delays and loses frames per link direction
(:meth:`NetworkHosts.set_link`; this kernel has no ``netem``). :func:`fly_on_hosts` flies a
scenario with the simulator, the service and the recorder on host ``gnd`` and each UAS'
``uas_host`` on host ``u<id>``, every process on UDP (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``:
shared memory would bypass the links), with discovery over the subnet by multicast or
through ``ROS_STATIC_PEERS`` alone.

Needs root (network namespaces) and, for radio links, ``/dev/net/tun``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


class NetworkHosts:
    """Network namespaces ``<tag><name>``, 10.77.0.<i+1>/24 each, on one bridge or radio links.

    ``multicast`` False: the hosts' interfaces send no multicast (unicast discovery only).
    ``radio``: the hosts' interfaces are TAPs of a :mod:`l2f_sim.radio_links` switch (see
    :meth:`set_link`) instead of veth ports of a kernel bridge. A context manager:
    :meth:`close` on exit.
    """

    def __init__(
        self, tag: str, names: list[str], multicast: bool = True, radio: bool = False
    ) -> None:
        self.names = list(names)
        self.multicast = multicast
        self.radio = radio
        self.bridge = f"{tag}br"
        self.namespaces = {n: f"{tag}{n}" for n in names}
        self.radio_stats: dict | None = None  # the switch's counters, once closed
        self._tag = tag
        self._made: list[str] = []
        self._switch: subprocess.Popen | None = None
        try:
            self._build_radio() if radio else self._build_bridge()
        except BaseException:
            self.close()
            raise

    def __enter__(self) -> NetworkHosts:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _add_namespaces(self) -> None:
        for name in self.names:
            _ip("netns", "add", self.namespaces[name])
            self._made.append(self.namespaces[name])

    def _build_bridge(self) -> None:
        _ip("netns", "add", self.bridge)
        self._made.append(self.bridge)
        br = ("-n", self.bridge)
        _ip(*br, "link", "set", "lo", "up")
        _ip(*br, "link", "add", "br0", "type", "bridge")
        _ip(*br, "link", "set", "br0", "up")
        self._add_namespaces()
        for i, name in enumerate(self.names):
            host_if, port = f"{self._tag}h{i}", self.port(name)
            _ip("link", "add", host_if, "type", "veth", "peer", "name", port)
            _ip("link", "set", host_if, "netns", self.namespaces[name], "name", "eth0")
            _ip("link", "set", port, "netns", self.bridge)
            _ip(*br, "link", "set", port, "master", "br0")
            _ip(*br, "link", "set", port, "up")
            self._configure(name)

    def _build_radio(self) -> None:
        self._add_namespaces()
        config = {"hosts": self.namespaces, "interface": "eth0", "seed": 0}
        self._switch = subprocess.Popen(
            [sys.executable, str(Path(__file__).with_name("radio_links.py")), json.dumps(config)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        if self._switch.stdout.readline().strip() != "ready":
            raise RuntimeError("l2f_sim.radio_links did not start")
        for name in self.names:
            self._configure(name)

    def _configure(self, name: str) -> None:
        h = ("-n", self.namespaces[name])
        _ip(*h, "link", "set", "lo", "up")
        _ip(*h, "addr", "add", f"{self.address(name)}/24", "dev", "eth0")
        _ip(*h, "link", "set", "eth0", "up", "multicast", "on" if self.multicast else "off")
        if self.multicast:
            _ip(*h, "route", "add", "224.0.0.0/4", "dev", "eth0")  # SPDP discovery

    def address(self, name: str) -> str:
        """Host ``name``'s address."""
        return f"10.77.0.{self.names.index(name) + 1}"

    @property
    def addresses(self) -> list[str]:
        """Every host's address, in the order of ``names``."""
        return [self.address(n) for n in self.names]

    def port(self, name: str) -> str:
        """The bridge port of host ``name``."""
        return f"{self._tag}p{self.names.index(name)}"

    def prefix(self, name: str) -> tuple[str, ...]:
        """Argv prefix that runs a command on host ``name``."""
        return ("ip", "netns", "exec", self.namespaces[name])

    def isolate(self, names: list[str]) -> None:
        """Cut ``names`` off from each other; each still reaches the hosts not listed."""
        for name in names:
            if self.radio:
                for other in names:
                    if other != name:
                        self.set_link(name, other, 0.0, 1.0)
                continue
            subprocess.run(
                ["ip", "netns", "exec", self.bridge, "bridge", "link", "set", "dev"]
                + [self.port(name), "isolated", "on"],
                check=True,
                capture_output=True,
            )

    def set_link(self, src: str, dst: str, delay_s: float, loss: float) -> None:
        """Radio hosts: frames from ``src`` to ``dst`` delayed ``delay_s`` [s], ``loss`` lost."""
        if self._switch is None:
            raise ValueError("set_link needs radio hosts (NetworkHosts(radio=True))")
        self._switch.stdin.write(f"link {src} {dst} {delay_s} {loss}\n")
        self._switch.stdin.flush()
        answer = self._switch.stdout.readline().strip()
        if answer != "ok":
            raise ValueError(f"l2f_sim.radio_links: {answer}")

    def close(self) -> None:
        """Stop the switch (its counters in ``radio_stats``), delete every namespace made."""
        if self._switch is not None:
            out, _ = self._switch.communicate(timeout=10.0)  # end of its input: it stops
            lines = out.strip().splitlines()
            self.radio_stats = json.loads(lines[-1]) if lines else None
            self._switch = None
        for ns in reversed(self._made):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        self._made.clear()


def vehicle_host(namespace: str) -> str:
    """The host of a node's namespace: ``u<id>`` for ``/uas_<id>``, else ``gnd``."""
    return f"u{namespace.removeprefix('/uas_')}" if namespace.startswith("/uas_") else "gnd"


def fly_on_hosts(
    sc, out: Path, ros_env: dict, hosts: NetworkHosts, during=None, ca_mpc_overrides=None
) -> Path:
    """Fly scenario ``sc`` (deconfliction on) with its nodes on ``hosts``; the bag's path.

    Hosts ``gnd`` and ``u<id>`` for every UAS must exist. ``during(started)``: called
    once the clock has started (``time.monotonic()`` then), while the fleet flies. A bag
    the recorder did not close is recovered into ``out / "bag_recovered"``, and that path
    returned.
    ``ca_mpc_overrides``: CA-MPC node parameters over the scenario's.

    Raises
    ------
    RuntimeError
        The simulator did not start or finish, or a node exited early (the message names
        it and holds the simulator log's end).
    """
    from l2f_sim.launcher import NodeSpec, ProcessGroup
    from l2f_sim.sim_cli import plan_scenario, run_duration, run_info_of, run_node_specs

    out.mkdir(parents=True)
    policy = sc.deconfliction.policy
    duration = run_duration(sc, plan_scenario(sc, out))
    specs = run_node_specs(
        sc,
        out,
        duration,
        1.0,
        True,
        policy,
        {**sc.deconfliction.ca_mpc_parameters(), **(ca_mpc_overrides or {})},
        run_info_of(sc, out, True, policy),
        compose=True,  # one uas_host per UAS: the vehicle's computer
        visualization=False,
    )
    bag = out / "bag"
    specs.append(
        NodeSpec("l2f_sim", "bag_recorder", "", {"bag_path": str(bag), "use_sim_time": True})
    )
    placed = [replace(s, prefix=hosts.prefix(vehicle_host(s.namespace))) for s in specs]
    env = dict(ros_env)
    env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"
    if hosts.multicast:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
    else:  # a host's own processes still meet on its loopback
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        env["ROS_STATIC_PEERS"] = ";".join(hosts.addresses)
    log = out / "logs" / "simulator.log"
    with ProcessGroup(env, out / "logs") as group:
        simulator = [group.start(s) for s in placed][0]
        started = _wait_for_line(log, "clock started", simulator, 90.0)
        if during is not None:
            during(started)
        simulator.wait(timeout=duration + 60.0)
        failed = group.check(required_only=True)
    text = log.read_text(errors="replace")
    if simulator.returncode != 0 or failed != [("simulator", 0)]:
        raise RuntimeError(f"run stopped: {failed}, simulator log: {text[-2000:]}")
    if "starting without" in text:
        raise RuntimeError(f"the simulator started without every stream: {text[-2000:]}")
    if not (bag / "metadata.yaml").is_file():
        # A recorder stopped before it closed the bag (its shutdown outlasting the grace
        # period on loaded cores) leaves the MCAP's complete chunks: recover them.
        from l2f_sim.bag import recover_bag

        recover_bag(bag, out / "bag_recovered")
        return out / "bag_recovered"
    return bag


def _wait_for_line(path: Path, text: str, proc, timeout_s: float) -> float:
    """time.monotonic() when ``text`` appears in the log ``path``; raise on exit or timeout."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists() and text in path.read_text(errors="replace"):
            return time.monotonic()
        if proc.poll() is not None:
            break
        time.sleep(0.02)
    tail = path.read_text(errors="replace")[-2000:] if path.exists() else ""
    raise RuntimeError(f"{text!r} not in {path.name}: {tail}")
