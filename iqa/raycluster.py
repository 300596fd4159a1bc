"""A real Ray cluster on one machine for tests and benchmarks: a head node in one network namespace and worker
nodes in others (`iqa.netns`), each a `ray start --block` process of its own, one CPU each by default."""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from pathlib import Path

from iqa.netns import Hosts

RAY = str(Path(sys.executable).with_name("ray"))
TOKEN_FILE = "auth_token"  # the cluster's shared secret, in its session folder (mode 0600)
OBJECT_STORE_BYTES = 200_000_000  # each node's shared-memory object store (the bench moves little data)
START_SECONDS = 60.0
ENV = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
NODES_ALIVE = """
import json, sys, time, ray
ray.init(address=sys.argv[1], log_to_driver=False, configure_logging=False)
end = time.monotonic() + float(sys.argv[3])
while sum(n["Alive"] for n in ray.nodes()) < int(sys.argv[2]) and time.monotonic() < end:
    time.sleep(0.2)
print(json.dumps(sorted(n["NodeManagerAddress"] for n in ray.nodes() if n["Alive"])))
"""


@dataclass
class RayNode:
    """One `ray start --block` process and where it runs."""

    host: str  # network namespace ("": this one)
    address: str
    process: subprocess.Popen
    log: Path


def descendants(pid: int) -> list[int]:
    """The processes below `pid` (Ray's raylet, object store and workers below a node's `ray start`)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(entry.name))
    out, todo = [], [pid]
    while todo:
        kids = children.get(todo.pop(), [])
        out += kids
        todo += kids
    return out


def _kill(pids: list[int]) -> None:
    """SIGKILL the processes that are still there."""
    for pid in pids:
        with suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)


@dataclass
class RayCluster:
    """A head and its workers; `address` is what `ray.init` and `iqa bench --ray` take."""

    hosts: Hosts
    head: RayNode
    workers: list[RayNode]
    env: dict[str, str]  # what a driver needs in its environment to join (the token's mode and file)
    port: int

    @property
    def address(self) -> str:
        """The head's GCS address (host:port)."""
        return f"{self.head.address}:{self.port}"

    def nodes(self) -> list[RayNode]:
        """The head, then the workers."""
        return [self.head, *self.workers]

    def run(self, host: str, argv: Sequence[str], timeout: float = 600) -> subprocess.CompletedProcess:
        """A command on one host (e.g. the bench's driver next to the head)."""
        return subprocess.run(self.hosts.cmd(host, list(argv)), capture_output=True, text=True, timeout=timeout,
                              env=self.env, check=False)

    def wait_alive(self, count: int, timeout: float = START_SECONDS) -> list[str]:
        """Wait until `count` nodes are alive (the head may not listen yet); their addresses."""
        end = time.monotonic() + timeout
        while True:
            dead = [n for n in self.nodes() if n.process.poll() is not None]
            if dead:
                raise RuntimeError(f"the Ray node on {dead[0].address} exited: {dead[0].log.read_text()[-2000:]}")
            left = max(end - time.monotonic(), 1.0)
            out = self.run(self.hosts.a, [sys.executable, "-c", NODES_ALIVE, self.address, str(count), str(left)],
                           left + 60)
            alive = json.loads(out.stdout.strip().splitlines()[-1]) if out.returncode == 0 else []
            if len(alive) >= count:
                return alive
            if time.monotonic() > end:
                raise RuntimeError(f"{len(alive)} of {count} Ray nodes alive after {timeout:.0f} s: "
                                   f"{out.stderr[-2000:]}")
            time.sleep(1.0)

    def kill(self, node: RayNode) -> None:
        """SIGKILL a node and everything under it, as a crashed machine would leave the cluster."""
        _kill([*descendants(node.process.pid), node.process.pid])
        node.process.wait(timeout=30)

    def wait_task(self, node: RayNode, task: str, timeout: float = 300) -> None:
        """Wait until a task of this name runs on the node (a Ray worker's process title names its task)."""
        title = f"ray::{task}".encode()
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for pid in descendants(node.process.pid):
                with suppress(OSError):
                    if Path(f"/proc/{pid}/cmdline").read_bytes().startswith(title):
                        return
            time.sleep(0.2)
        raise TimeoutError(f"no {task} task ran on {node.address} within {timeout:.0f} s")


def _start(hosts: Hosts, host: str, address: str, args: list[str], log: Path, env: dict[str, str]) -> RayNode:
    """One node's `ray start --block`, its output in `log`."""
    with log.open("w") as out:
        process = subprocess.Popen(hosts.cmd(host, [RAY, "start", f"--node-ip-address={address}", *args,
                                                    f"--object-store-memory={OBJECT_STORE_BYTES}",
                                                    "--disable-usage-stats", "--block"]),
                                   stdout=out, stderr=subprocess.STDOUT, env=env, start_new_session=True)
    return RayNode(host, address, process, log)


def _stop(node: RayNode) -> None:
    """Stop a node (SIGTERM: `ray start --block` stops its processes), killing what is left after a while."""
    if node.process.poll() is None:
        node.process.terminate()
        with suppress(subprocess.TimeoutExpired):
            node.process.wait(timeout=20)
    _kill(descendants(node.process.pid))
    if node.process.poll() is None:
        node.process.kill()
        node.process.wait(timeout=10)


def token_env(folder: Path) -> dict[str, str]:
    """A new random token in `folder` (readable by its owner only) and the environment that makes Ray nodes and
    drivers require it."""
    path = folder / TOKEN_FILE
    path.touch(mode=0o600)
    path.write_text(secrets.token_hex(32))
    return {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN_PATH": str(path)}


@contextmanager
def ray_cluster(hosts: Hosts, folder: Path, port: int = 6379, cpus: int = 1, worker: bool = True,
                token: bool = True) -> Iterator[RayCluster]:
    """A head on host a (and a worker on host b), `cpus` CPUs each, requiring a token of their own unless
    `token` is False; their logs in `folder` (their session files in a short temporary folder: Ray's sockets
    live there and a socket's path has at most 107 bytes); stopped on leaving."""
    folder.mkdir(parents=True, exist_ok=True)
    sessions = Path(tempfile.mkdtemp(prefix="iqa-ray-"))
    env = {**ENV, **(token_env(sessions) if token else {"RAY_AUTH_MODE": "disabled"})}
    head_address = f"{hosts.addr_a}:{port}"
    head = _start(hosts, hosts.a, hosts.addr_a,
                  ["--head", f"--port={port}", f"--num-cpus={cpus}", "--include-dashboard=false",
                   f"--temp-dir={sessions / 'head'}"], folder / "head.log", env)
    cluster = RayCluster(hosts, head, [], env, port)
    try:
        cluster.wait_alive(1)
        if worker:
            cluster.workers.append(_start(hosts, hosts.b, hosts.addr_b,
                                          [f"--address={head_address}", f"--num-cpus={cpus}",
                                           f"--temp-dir={sessions / 'worker'}"], folder / "worker.log", env))
            cluster.wait_alive(2)
        yield cluster
    finally:
        for node in reversed(cluster.nodes()):
            _stop(node)
        shutil.rmtree(sessions, ignore_errors=True)
