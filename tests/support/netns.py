"""Two test hosts on one machine: network namespaces joined by a veth pair (private test addresses only)."""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

SUBNET = "10.213.{n}.{host}/30"


def available() -> bool:
    """Whether this process may create network namespaces (root with iproute2)."""
    return os.geteuid() == 0 and shutil.which("ip") is not None


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


@dataclass(frozen=True)
class Hosts:
    """Two namespaces and the address of each on the link between them."""

    a: str
    b: str
    addr_a: str
    addr_b: str

    def cmd(self, host: str, argv: list[str]) -> list[str]:
        """A command line that runs `argv` inside namespace `host`."""
        return ["ip", "netns", "exec", host, *argv]


@contextmanager
def two_hosts(tag: str) -> Iterator[Hosts]:
    """Create namespaces `<tag>a` and `<tag>b` with a veth link and loopback up; remove them afterwards."""
    a, b = f"{tag}a", f"{tag}b"
    n = os.getpid() % 250
    va, vb = f"v{tag}a"[:15], f"v{tag}b"[:15]
    try:
        _ip("netns", "add", a)
        _ip("netns", "add", b)
        _ip("link", "add", va, "type", "veth", "peer", "name", vb)
        _ip("link", "set", va, "netns", a)
        _ip("link", "set", vb, "netns", b)
        ips = (SUBNET.format(n=n, host=1), SUBNET.format(n=n, host=2))
        for ns, dev, ip in ((a, va, ips[0]), (b, vb, ips[1])):
            _ip("-n", ns, "addr", "add", ip, "dev", dev)
            _ip("-n", ns, "link", "set", dev, "up")
            _ip("-n", ns, "link", "set", "lo", "up")
        yield Hosts(a, b, ips[0].split("/")[0], ips[1].split("/")[0])
    finally:
        for ns in (a, b):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, check=False)
