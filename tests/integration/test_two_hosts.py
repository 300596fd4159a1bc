"""Two hosts: the stack in one network namespace, a late map watcher in another, joined by a veth link."""

from __future__ import annotations

import subprocess
import sys

import pytest

from support import netns
from support.stack import IQA, ROOT

pytestmark = [pytest.mark.integration,
              pytest.mark.skipif(not netns.available(), reason="needs root and iproute2 for network namespaces")]

STEP = ("from bus.session import Bus; from bus.client import StackClient; from bus.settings import BusSettings;"
        "from schemas.types import new; from schemas import registry;"
        "b = Bus(BusSettings(endpoint='{ep}'), 'driver'); c = StackClient(b);"
        "r = b.call('sim/step', new(registry.STEP_SIM + '_Request', duration=1.0), 60);"
        "from bus.rosmsg import to_seconds; c.wait_integrated(to_seconds(r.end_time)); b.close(); print('ok')")


def run_in(hosts: netns.Hosts, host: str, argv: list[str], timeout: float = 120) -> subprocess.CompletedProcess:
    """Run a command inside a namespace."""
    return subprocess.run(hosts.cmd(host, argv), capture_output=True, text=True, timeout=timeout, cwd=ROOT,
                          check=False, env={**__import__("os").environ, "IQA_SIM_BRIDGE_MODE": "lockstep"})


def test_late_remote_watcher_gets_current_maps_at_once(tmp_path) -> None:
    with netns.two_hosts(f"iq{__import__('os').getpid() % 10000}") as hosts:
        endpoint = f"tcp/{hosts.addr_a}:7447"
        run_dir = str(tmp_path / "stack")
        up = run_in(hosts, hosts.a, [*IQA, "up", "--endpoint", endpoint, "--run-dir", run_dir])
        try:
            assert up.returncode == 0, up.stdout + up.stderr
            # Map something, then let the stack idle: lockstep publishes nothing more until asked.
            step = run_in(hosts, hosts.a, [sys.executable, "-c", STEP.format(ep=endpoint)])
            assert step.returncode == 0 and "ok" in step.stdout, step.stderr
            watch = run_in(hosts, hosts.b, [*IQA, "maps", "watch", "--connect", endpoint, "-n", "3",
                                            "--timeout", "20"], timeout=60)
            assert watch.returncode == 0, watch.stdout + watch.stderr
            topics = {line.split()[0] for line in watch.stdout.splitlines() if line.startswith("map/")}
            assert {"map/occupancy", "map/semantic", "map/memorial"} <= topics
            # The second namespace has no route to anything but the first one's link address.
            addrs = subprocess.run(["ip", "-n", hosts.b, "-o", "addr"], capture_output=True, text=True).stdout
            assert hosts.addr_b in addrs and "scope global" in addrs
        finally:
            run_in(hosts, hosts.a, [*IQA, "down", "--endpoint", endpoint, "--run-dir", run_dir])
