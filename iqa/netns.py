"""Hosts on one machine for tests and benchmarks: network namespaces joined by veth pairs (private addresses)."""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

SUBNET = "10.213.{n}.{host}/30"
REMOTE_SUBNET = "10.214.{n}.{host}/30"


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
        """A command line that runs `argv` inside namespace `host` (here, if it is "")."""
        return ["ip", "netns", "exec", host, *argv] if host else list(argv)


def _veth_up(ends: tuple[tuple[str | None, str, str], ...]) -> None:
    """Address and bring up each (namespace or None for this one, device, address) end, with loopback."""
    for ns, dev, ip in ends:
        where = ["-n", ns] if ns else []
        _ip(*where, "addr", "add", ip, "dev", dev)
        _ip(*where, "link", "set", dev, "up")
        if ns:
            _ip("-n", ns, "link", "set", "lo", "up")


@contextmanager
def remote_host(tag: str) -> Iterator[Hosts]:
    """A namespace `<tag>` linked by veth to this process's namespace (a = here, b = the remote one)."""
    n = os.getpid() % 250
    here, there = f"v{tag}h"[:15], f"v{tag}r"[:15]
    ips = (REMOTE_SUBNET.format(n=n, host=1), REMOTE_SUBNET.format(n=n, host=2))
    try:
        _ip("netns", "add", tag)
        _ip("link", "add", here, "type", "veth", "peer", "name", there)
        _ip("link", "set", there, "netns", tag)
        _veth_up(((None, here, ips[0]), (tag, there, ips[1])))
        yield Hosts("", tag, ips[0].split("/")[0], ips[1].split("/")[0])
    finally:
        subprocess.run(["ip", "link", "del", here], capture_output=True, check=False)
        subprocess.run(["ip", "netns", "del", tag], capture_output=True, check=False)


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
        _veth_up(((a, va, ips[0]), (b, vb, ips[1])))
        yield Hosts(a, b, ips[0].split("/")[0], ips[1].split("/")[0])
    finally:
        for ns in (a, b):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, check=False)
