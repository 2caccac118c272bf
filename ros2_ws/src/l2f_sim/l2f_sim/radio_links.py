"""User-space Ethernet switch between network namespaces, with a delay and a loss per link.

This kernel offers no ``netem`` queueing discipline and no ``gact`` action, so delay and
loss cannot be put on a veth pair. Instead each host gets a TAP interface whose frames
this process reads and forwards to every other host's TAP, after the delay and with the
loss of the link ``(from, to)``: a frame lost on the way is an IP fragment lost, and a UDP
datagram missing one fragment is lost whole, as on a radio link. Every frame is flooded
to every other host (a host's kernel drops unicast frames for other addresses); with a
handful of hosts that costs less than learning addresses.

Run as ``python radio_links.py CONFIG_JSON``, as root::

    {"hosts": {"gnd": "ns_gnd", "u1": "ns_u1"}, "interface": "radio0", "seed": 0,
     "links": [["u1", "u2", 0.1, 0.25]]}

Each host ``name`` gets interface ``interface`` in namespace ``ns`` (no address: the
caller assigns them); ``links`` gives ``[from, to, delay_s, loss]`` (default 0 and 0).
It prints ``ready`` once every interface is in its namespace. Then it reads commands on
stdin, one per line: ``link FROM TO DELAY_S LOSS`` changes one direction, ``stats``
prints the counters as one JSON line. On end of input it prints the counters and exits.
Counters per link ``"from>to"``: frames ``sent`` on, ``dropped`` on it.
"""

from __future__ import annotations

import fcntl
import heapq
import json
import os
import random
import select
import struct
import subprocess
import sys
import time

_TUNSETIFF = 0x400454CA
_IFF_TAP = 0x0002
_IFF_NO_PI = 0x1000


def _open_tap(name: str) -> int:
    fd = os.open("/dev/net/tun", os.O_RDWR | os.O_NONBLOCK)
    fcntl.ioctl(fd, _TUNSETIFF, struct.pack("16sH", name.encode(), _IFF_TAP | _IFF_NO_PI))
    return fd


class Switch:
    """The TAP interfaces of every host and the links between them."""

    def __init__(self, hosts: dict[str, str], interface: str, seed: int) -> None:
        self.names = list(hosts)
        self.fds: dict[str, int] = {}
        for i, (name, ns) in enumerate(hosts.items()):
            temp = f"l2frl{os.getpid() % 100000}x{i}"  # unique in this namespace until moved
            self.fds[name] = _open_tap(temp)
            subprocess.run(
                ["ip", "link", "set", temp, "netns", ns, "name", interface],
                check=True,
                capture_output=True,
            )
        self._host_of = {fd: name for name, fd in self.fds.items()}
        self.links = {(a, b): (0.0, 0.0) for a in self.names for b in self.names if a != b}
        self.sent = dict.fromkeys(self.links, 0)
        self.dropped = dict.fromkeys(self.links, 0)
        self._rng = random.Random(seed)
        self._queue: list[tuple[float, int, int, bytes]] = []  # (due, order, fd, frame)
        self._order = 0

    def set_link(self, src: str, dst: str, delay_s: float, loss: float) -> None:
        if (src, dst) not in self.links:
            raise ValueError(f"no link {src!r} -> {dst!r}")
        if not (delay_s >= 0.0 and 0.0 <= loss <= 1.0):
            raise ValueError(f"link {src}>{dst}: delay_s {delay_s!r}, loss {loss!r}")
        self.links[(src, dst)] = (float(delay_s), float(loss))

    def stats(self) -> dict:
        return {
            f"{a}>{b}": {"sent": self.sent[(a, b)], "dropped": self.dropped[(a, b)]}
            for a, b in self.links
        }

    def _forward(self, src: str, frame: bytes, now: float) -> None:
        for dst in self.names:
            if dst == src:
                continue
            delay, loss = self.links[(src, dst)]
            if loss > 0.0 and self._rng.random() < loss:
                self.dropped[(src, dst)] += 1
                continue
            self.sent[(src, dst)] += 1
            self._order += 1  # equal delays keep the frames' order
            heapq.heappush(self._queue, (now + delay, self._order, self.fds[dst], frame))

    def _deliver_due(self, now: float) -> None:
        while self._queue and self._queue[0][0] <= now:
            _, _, fd, frame = heapq.heappop(self._queue)
            try:
                os.write(fd, frame)
            except OSError:
                pass  # interface down or queue full: the frame is lost, as on air

    def run(self, commands: int) -> None:
        """Forward until the file descriptor ``commands`` reaches its end."""
        inputs = [*self.fds.values(), commands]
        pending = b""
        while True:
            now = time.monotonic()
            wait = max(0.0, self._queue[0][0] - now) if self._queue else 0.5
            ready, _, _ = select.select(inputs, [], [], wait)
            now = time.monotonic()
            for fd in ready:
                if fd == commands:
                    chunk = os.read(commands, 4096)
                    if not chunk:
                        return
                    *lines, pending = (pending + chunk).split(b"\n")
                    for line in lines:
                        if line.strip():
                            self._command(line.decode(errors="replace").split())
                    continue
                src = self._host_of[fd]
                while True:
                    try:
                        frame = os.read(fd, 65536)
                    except BlockingIOError:
                        break
                    self._forward(src, frame, now)
            self._deliver_due(time.monotonic())

    def _command(self, words: list[str]) -> None:
        try:
            if words[:1] == ["link"] and len(words) == 5:
                self.set_link(words[1], words[2], float(words[3]), float(words[4]))
                print("ok", flush=True)
            elif words == ["stats"]:
                print(json.dumps(self.stats()), flush=True)
            else:
                raise ValueError(f"unknown command {' '.join(words)!r}")
        except ValueError as exc:
            print(f"error: {exc}", flush=True)


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    config = json.loads(argv[1])
    switch = Switch(config["hosts"], config.get("interface", "radio0"), config.get("seed", 0))
    for src, dst, delay_s, loss in config.get("links", []):
        switch.set_link(src, dst, delay_s, loss)
    print("ready", flush=True)
    try:
        switch.run(sys.stdin.fileno())
    finally:
        print(json.dumps(switch.stats()), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
