"""Two hosts: the secure stack in one network namespace, remote users with their roles in another.

The robot's host runs `iqa up --secure` on its link address; the other host holds the role folders (here the
same files) and reaches only that address. Every refusal is checked on the wire: what the router lets through is
what a trusted client on the robot's host hears.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from iqa import netns
from support.episodes import local_episode
from support.stack import IQA, ROOT

pytestmark = [pytest.mark.integration,
              pytest.mark.skipif(not netns.available(), reason="needs root and iproute2 for network namespaces")]

PORT = 7447
PROBES = [sys.executable, "-m", "support.secure_probes"]
ENV = {**os.environ, "IQA_SIM_BRIDGE_MODE": "lockstep", "IQA_PERCEPTION_DETECTOR": "oracle",
       "PYTHONPATH": f"{ROOT}:{ROOT / 'tests'}"}


@dataclass(frozen=True)
class Robot:
    """The secure stack on host a."""

    hosts: netns.Hosts
    endpoint: str
    creds: Path
    run_dir: Path

    def run(self, host: str, argv: list[str], timeout: float = 120) -> subprocess.CompletedProcess:
        return subprocess.run(self.hosts.cmd(host, argv), capture_output=True, text=True, timeout=timeout,
                              cwd=ROOT, env=ENV, check=False)

    def remote(self, *args: str, role: str, timeout: float = 120) -> subprocess.CompletedProcess:
        """An `iqa` command on host b with one role's credentials."""
        return self.run(self.hosts.b, [*IQA, *args, "--connect", self.endpoint, "--secure", str(self.creds),
                                       "--role", role], timeout)

    def probe(self, host: str, *args: str, timeout: float = 120) -> dict:
        out = self.run(host, [*PROBES, args[0], self.endpoint, str(self.creds), *args[1:]], timeout)
        assert out.returncode == 0, out.stdout + out.stderr
        return json.loads(out.stdout.splitlines()[-1])


@pytest.fixture(scope="module")
def robot(tmp_path_factory) -> Iterator[Robot]:
    tmp = tmp_path_factory.mktemp("two-hosts")
    with netns.two_hosts(f"iq{os.getpid() % 10000}") as hosts:
        creds, run_dir = tmp / "creds", tmp / "stack"
        made = subprocess.run([*IQA, "secure", "init", str(creds), "--host", hosts.addr_a], capture_output=True,
                              text=True, cwd=ROOT, check=False)
        assert made.returncode == 0, made.stderr
        r = Robot(hosts, f"tls/{hosts.addr_a}:{PORT}", creds, run_dir)
        up = r.run(hosts.a, [*IQA, "up", "--secure", str(creds), "--endpoint", r.endpoint, "--run-dir", str(run_dir)])
        try:
            assert up.returncode == 0, up.stdout + up.stderr
            r.probe(hosts.a, "prepare")
            yield r
        finally:
            r.run(hosts.a, [*IQA, "down", "--endpoint", r.endpoint, "--run-dir", str(run_dir)])


def passwords(creds: Path) -> list[str]:
    return [(creds / role / "password").read_text().strip() for role in ("robot", "operator", "viewer")]


def test_the_secure_stack_listens_on_its_tls_address_and_its_own_processes_dial_it_on_loopback(robot) -> None:
    listeners = robot.run(robot.hosts.a, ["ss", "-ltnuH"]).stdout.split("\n")
    assert sorted(line.split()[4] for line in listeners if line.strip()) == [f"{robot.hosts.addr_a}:{PORT}",
                                                                            f"127.0.0.1:{PORT}"]
    # On loopback the stack's samples block instead of dropping: a lockstep barrier waits for every one.
    dialled = robot.run(robot.hosts.a, ["ss", "-tnH", "state", "established", f"( dport = :{PORT} )"]).stdout
    peers = [line.split()[-1] for line in dialled.splitlines() if line.strip()]
    assert len(peers) == 5 and set(peers) == {f"127.0.0.1:{PORT}"}, dialled


def test_clients_without_the_right_credentials_are_refused_at_the_door(robot) -> None:
    assert robot.probe(robot.hosts.b, "refusals") == {
        "no_credentials": "refused", "wrong_password": "refused", "plain_tcp": "refused",
        "no_client_certificate": "refused"}


def test_a_late_viewer_gets_the_current_maps_and_the_status(robot) -> None:
    watch = robot.remote("maps", "watch", "-n", "3", "--timeout", "20", role="viewer", timeout=60)
    assert watch.returncode == 0, watch.stdout + watch.stderr
    topics = {line.split()[0] for line in watch.stdout.splitlines() if line.startswith("map/")}
    assert {"map/occupancy", "map/semantic", "map/memorial"} <= topics
    status = robot.remote("status", "--json", role="viewer")
    assert status.returncode == 0, status.stderr
    rows = {row["name"]: row for row in json.loads(status.stdout)}
    assert set(rows) == {"sim_bridge", "perception", "mapping", "planner", "manipulation"}
    assert all(row["token"] and row["state"] == "ready" for row in rows.values()), rows


def test_a_viewer_can_neither_reset_nor_ask_nor_write_the_memory(robot) -> None:
    replies = robot.probe(robot.hosts.b, "calls", "viewer", "sim/reset", "qa/ask", "mapping/finish_task")
    assert replies == {"sim/reset": [], "qa/ask": [], "mapping/finish_task": []}
    ask = robot.remote("ask", "Is there an apple in the room?", role="viewer")
    assert ask.returncode == 1 and "viewer role may not call qa/ask" in ask.stderr


def test_remote_puts_on_scans_and_tf_reach_no_trusted_subscriber(robot) -> None:
    listener = subprocess.Popen(robot.hosts.cmd(robot.hosts.a, [*PROBES, "listen", robot.endpoint, str(robot.creds)]),
                                cwd=ROOT, env=ENV, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
    try:
        assert listener.stdout.readline().strip() == "listening"
        for role in ("viewer", "operator", "robot"):  # the robot's own puts are the control: they must be heard
            assert robot.probe(robot.hosts.b, "forge", role) == {"sent": 10}
        out, err = listener.communicate("stop\n", timeout=30)  # it stops counting only now
    finally:
        listener.kill()
    assert json.loads(out.splitlines()[-1])["forged"] == 10, err  # the robot's ten, none of the others'


def test_an_operator_gets_the_same_answer_as_plain_mode_and_cannot_reset(robot) -> None:
    question = "Is there an apple in the room?"
    robot.probe(robot.hosts.a, "prepare")  # the fixed arrangement, as the plain stack tests use
    ask = robot.remote("ask", question, "--json", role="operator", timeout=600)
    assert ask.returncode == 0, ask.stdout + ask.stderr
    answer = json.loads(ask.stdout)
    local = local_episode(question)
    assert (answer["answer"], answer["steps"], answer["visited"]) == (local.answer, local.steps, local.visited)
    assert answer["answer"] == "yes"
    assert robot.probe(robot.hosts.b, "calls", "operator", "sim/reset", "mapping/finish_task") == {
        "sim/reset": [], "mapping/finish_task": []}


def test_no_password_in_logs_status_or_process_lines(robot) -> None:
    status = robot.run(robot.hosts.a, [*IQA, "status", "--endpoint", robot.endpoint, "--secure", str(robot.creds),
                                       "--role", "robot", "--run-dir", str(robot.run_dir), "--json"])
    assert status.returncode == 0, status.stderr
    assert all(row["state"] == "RUNNING" for row in json.loads(status.stdout))
    processes = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True, check=True).stdout
    logs = "".join(p.read_text(errors="replace") for p in robot.run_dir.glob("*.log"))
    config = (robot.run_dir / "supervisord.conf").read_text()
    assert "mutual TLS, a password per role and access control" in logs
    for secret in passwords(robot.creds):
        for where, text in (("status", status.stdout), ("ps", processes), ("logs", logs), ("config", config)):
            assert secret not in text, where


def test_an_open_router_is_refused_and_an_insecure_one_warns_at_every_start(robot) -> None:
    router = [sys.executable, "-m", "bus.router_main"]
    env = {**ENV, "IQA_BUS_ENDPOINT": f"tcp/0.0.0.0:{PORT + 1}"}
    host_b = robot.hosts.b
    refused = subprocess.run(robot.hosts.cmd(host_b, router), capture_output=True, text=True, env=env, cwd=ROOT,
                             timeout=60, check=False)
    assert refused.returncode == 2 and "iqa secure init" in refused.stderr and "--insecure" in refused.stderr
    for _ in range(2):  # each start warns
        proc = subprocess.Popen(robot.hosts.cmd(host_b, router), env={**env, "IQA_BUS_INSECURE": "true"}, cwd=ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            warning = next(line for line in proc.stdout if "INSECURE" in line or "listening" in line)
        finally:
            proc.terminate()
            proc.communicate(timeout=30)
        assert "INSECURE" in warning and f"tcp/0.0.0.0:{PORT + 1}" in warning
