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

Radio links with delay and loss: this kernel has no ``netem``, so the second kind of host
net replaces the bridge by :mod:`l2f_sim.radio_links` (a user-space switch between TAP
interfaces with a delay and a loss per direction). Over V2V links that delay every frame
and lose a share of them, the head-on is still resolved and the pair kept apart; the
switch's counters show that frames were delayed and lost. Over V2V links slower than the
lead, the high follows the proposals that reach it after their ``apply_at``.

Needs root (network namespaces); skipped otherwise.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest

from l2f_sim.net_hosts import NetworkHosts, fly_on_hosts

pytestmark = [pytest.mark.system, pytest.mark.slow]


def _usable_hosts(tag: str, **kwargs):
    """``NetworkHosts(tag, ["gnd", "u1", "u2"], **kwargs)``, closed after; skip where refused."""
    try:
        made = NetworkHosts(tag, ["gnd", "u1", "u2"], **kwargs)
    except (subprocess.CalledProcessError, RuntimeError, OSError) as exc:
        pytest.skip(f"cannot build network hosts here: {getattr(exc, 'stderr', '') or exc}")
    try:
        # ip netns exec mounts a sysfs of its own: refused in some containers.
        probe = subprocess.run([*made.prefix("u1"), "true"], capture_output=True, text=True)
        if probe.returncode != 0:
            pytest.skip(f"cannot run in a network namespace here: {probe.stderr.strip()}")
        yield made
    finally:
        made.close()


@pytest.fixture(params=["multicast", "static_peers"])
def hosts(request):
    """The ground and two vehicles; discovery by multicast or by static peers only."""
    if os.geteuid() != 0 or not (shutil.which("ip") and shutil.which("bridge")):
        pytest.skip("network namespaces need root and iproute2 (ip, bridge)")
    multicast = request.param == "multicast"
    yield from _usable_hosts(f"l2f{os.getpid() % 10000}", multicast=multicast)


def _fly_headon(out: Path, ros_env: dict, hosts: NetworkHosts, during=None, overrides=None):
    """Fly the 2-UAS head-on across ``hosts``; (bag metrics, events, scenario).

    ``overrides``: CA-MPC node parameters over the scenario's.
    """
    from l2f_sim.analysis import analyze_bag
    from l2f_sim.bag import l2f_typestore, read_bag
    from l2f_sim.fleet import CA_MPC, executable_installed
    from l2f_sim.scenario import load_scenario

    if not executable_installed(*CA_MPC):
        pytest.skip("l2f_deconflict's ca_mpc_node is not installed")
    sc = load_scenario("headon_2uas")
    bag = fly_on_hosts(sc, out, ros_env, hosts, during, ca_mpc_overrides=overrides)
    events = [r.msg for r in read_bag(bag, l2f_typestore(), ["/l2f/events"])]
    return analyze_bag(bag, typestore=l2f_typestore()), events, sc


def test_vehicles_on_their_own_hosts_resolve_over_udp_and_survive_a_partition(
    tmp_path, ros_env, hosts
):
    cut = {}

    def partition(started: float) -> None:
        # The head-on is resolved in the first cycles; then the vehicles lose each other.
        time.sleep(max(0.0, started + 1.0 - time.monotonic()))
        hosts.isolate(["u1", "u2"])
        cut["at"] = time.monotonic() - started

    m, events, sc = _fly_headon(tmp_path / "run", ros_env, hosts, partition)
    # Resolved across the link: UAS 1 (low) adopted, UAS 2 noted the adoption it was sent.
    by = {(e.uas_id, e.code) for e in events}
    assert (1, "resolved") in by and (2, "adoption_noted") in by, sorted(by)
    # The partition: each UAS' look-ahead of the other expired once, after the cut.
    expired = [e for e in events if e.code == "peer_expired"]
    assert sorted((e.uas_id, e.peer_id) for e in expired) == [(1, 2), (2, 1)], expired
    assert all(
        e.header.stamp.sec + 1e-9 * e.header.stamp.nanosec > cut["at"] - 0.5 for e in expired
    )
    # The ground heard both vehicles the whole flight (its links were not cut) ...
    assert all(n >= 55 for n in m.lookahead_counts.values()), m.lookahead_counts
    # ... and the pair stayed apart.
    assert m.min_separation_m >= sc.delta, m.pairs
    assert not m.collisions


@pytest.fixture
def radio_hosts():
    """The ground and two vehicles on a ``radio_links.py`` switch (multicast discovery)."""
    if os.geteuid() != 0 or not shutil.which("ip") or not os.path.exists("/dev/net/tun"):
        pytest.skip("radio links need root, iproute2 and /dev/net/tun")
    yield from _usable_hosts(f"l2r{os.getpid() % 10000}", radio=True)


V2V_DELAY_S = 0.1
V2V_LOSS = 0.25


def test_vehicles_resolve_over_delayed_lossy_radio_links(tmp_path, ros_env, radio_hosts):
    """V2V frames 100 ms late and a quarter of them lost; the ground links clean."""
    for a, b in (("u1", "u2"), ("u2", "u1")):
        radio_hosts.set_link(a, b, V2V_DELAY_S, V2V_LOSS)
    m, events, sc = _fly_headon(tmp_path / "run", ros_env, radio_hosts)
    radio_hosts.close()
    stats = radio_hosts.radio_stats
    # The V2V traffic did cross the lossy links (a look-ahead of the plan is one frame, a
    # revised one two: lost whole when one of them is) ...
    for link in ("u1>u2", "u2>u1"):
        sent, dropped = stats[link]["sent"], stats[link]["dropped"]
        assert sent > 100 and 0.15 < dropped / (sent + dropped) < 0.35, stats
    # ... and the head-on was still resolved by the low, the pair kept apart.
    codes = {(e.uas_id, e.code) for e in events}
    assert (1, "resolved") in codes, sorted(codes)
    assert m.min_separation_m >= sc.delta, m.pairs
    assert not m.collisions
    # The ground's links are clean: it heard every look-ahead of both.
    assert all(n >= 55 for n in m.lookahead_counts.values()), m.lookahead_counts


def test_a_proposal_slower_than_the_lead_is_followed_by_the_high(tmp_path, ros_env, radio_hosts):
    """V2V frames 0.3 s late, longer than the 0.2 s lead, and every exchange through the high
    (``adopt_when_clear`` off): each proposal reaches the high after its ``apply_at``. The
    low, timed out, flies its revision; the high revises against it on arrival."""
    for a, b in (("u1", "u2"), ("u2", "u1")):
        radio_hosts.set_link(a, b, 0.3, 0.0)
    overrides = {"adopt_when_clear": False, "repeat_proposal": True, "follow_late_proposal": True}
    m, events, sc = _fly_headon(tmp_path / "run", ros_env, radio_hosts, overrides=overrides)
    codes = {(e.uas_id, e.code) for e in events}
    assert (1, "exchange_timeout") in codes and (2, "late_proposal_followed") in codes, codes
    assert m.min_separation_m >= sc.delta, m.pairs
    assert not m.collisions
