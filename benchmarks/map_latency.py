"""Camera-frame-to-map latency on the bus, map message sizes and odometry error, on the real stack.

Starts the stack under the process manager, drives a route, and for every camera frame measures the
wall time from the frame's publication (its rmw_zenoh source timestamp) to (a) its detections arriving
and (b) the first semantic map that includes it arriving, in a separate client process (this one).
Reports p50/p95, message sizes, odometry error against sim truth, and the real-time factor (sim seconds
of the route per wall second until all of it is mapped; in lockstep mode the simulation runs as fast as
it can). `--secure` runs the stack with mutual TLS, passwords and access control; `--compare` runs plain
and secure stacks alternately, `--rounds` times each, for a side-by-side table; `--fanout 1,8,32 [--stall]`
adds that many outside subscriber sessions on every topic a viewer reads, one of them stopped with --stall;
with `--remote` they join from a second network namespace (a veth link, needs root) as the viewer role of a
secure stack listening on every interface, as remote users would.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
from common import command_line, machine

from bus.client import StackClient
from bus.rosmsg import pose_matrix, to_seconds
from bus.session import Bus
from bus.settings import BusSettings
from iqa import netns
from schemas import registry
from schemas.registry import TopicName
from schemas.types import encode
from world.geometry import pose_xyz_yaw
from world.scene import DEFAULT_SCENE, load_scene

ROOT = Path(__file__).resolve().parents[1]
ROUTE = [(1.6, 3.03, 0.16), (1.6, 3.03, -1.4), (1.6, 2.5, -1.57), (1.6, 2.5, 1.57), (1.1, 2.95, 0.16)]


def free_endpoint() -> str:
    """A loopback endpoint with a free port."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def iqa(*args: str, env: dict[str, str]) -> None:
    """Run an iqa command, failing loudly."""
    out = subprocess.run([sys.executable, "-m", "iqa.cli", *args], cwd=ROOT, capture_output=True, text=True,
                         env={**os.environ, **env}, check=False)
    if out.returncode != 0:
        raise SystemExit(out.stdout + out.stderr)


def percentiles(values: list[float]) -> dict[str, float]:
    """p50 and p95 in ms."""
    if not values:
        return {"n": 0}
    a = 1e3 * np.asarray(values)
    return {"n": len(values), "p50_ms": round(float(np.percentile(a, 50)), 1),
            "p95_ms": round(float(np.percentile(a, 95)), 1)}


class Timings:
    """Receive times of frames, detections and maps by stamp."""

    def __init__(self, bus: Bus) -> None:
        self.lock = threading.Lock()
        self.frame_sent: dict[float, float] = {}
        self.det_recv: dict[float, float] = {}
        self.maps: list[tuple[float, float]] = []  # (map stamp, receive time)
        self.sizes: dict[str, int] = {}
        self.odom: dict[float, np.ndarray] = {}
        self.truth: dict[float, np.ndarray] = {}
        bus.subscribe(TopicName.CAMERA_DEPTH, self._frame)
        bus.subscribe(TopicName.DETECTIONS, self._det)
        bus.subscribe(TopicName.MAP_SEMANTIC, lambda s: self._map(s, TopicName.MAP_SEMANTIC))
        bus.subscribe(TopicName.MAP_OCCUPANCY, lambda s: self._size(s, TopicName.MAP_OCCUPANCY))
        bus.subscribe(TopicName.ODOM, self._odom)
        bus.subscribe(TopicName.SIM_TRUTH, self._truth)

    def _stamp(self, s) -> float:
        return round(to_seconds(s.msg.header.stamp), 3)

    def _frame(self, s) -> None:
        with self.lock:
            self.frame_sent[self._stamp(s)] = s.attachment.source_timestamp * 1e-9

    def _det(self, s) -> None:
        with self.lock:
            self.det_recv[self._stamp(s)] = time.time()

    def _size(self, s, topic: str) -> None:
        with self.lock:
            self.sizes[topic] = len(encode(s.msg, registry.topic(topic).type))

    def _map(self, s, topic: str) -> None:
        self._size(s, topic)
        with self.lock:
            self.maps.append((self._stamp(s), time.time()))

    def _odom(self, s) -> None:
        with self.lock:
            self.odom[self._stamp(s)] = pose_matrix(s.msg.pose.pose)

    def _truth(self, s) -> None:
        with self.lock:
            self.truth[self._stamp(s)] = pose_matrix(s.msg.robot_pose)

    def latencies(self) -> tuple[list[float], list[float]]:
        """Frame -> detections and frame -> first map including it, in seconds."""
        with self.lock:
            det = [self.det_recv[t] - sent for t, sent in self.frame_sent.items() if t in self.det_recv]
            maps = sorted(self.maps)
            to_map = []
            for t, sent in self.frame_sent.items():
                later = [recv for stamp, recv in maps if stamp >= t]
                if later:
                    to_map.append(min(later) - sent)
            return det, to_map


def start_listeners(endpoint: str, sessions: int, stall: bool, remote: netns.Hosts | None = None,
                    creds: Path | None = None) -> list[subprocess.Popen]:
    """Outside subscriber sessions on every viewer topic (`listeners.py`), in the `remote` namespace as the viewer
    if given; with `stall`, one of them in a process of its own that is then stopped (SIGSTOP) and never reads
    again."""
    counts = [sessions - 1, 1] if stall and sessions > 1 else [sessions]
    secure = ["--secure", str(creds)] if creds else []
    argvs = [[sys.executable, str(ROOT / "benchmarks" / "listeners.py"), endpoint, str(n), *secure]
             for n in counts if n > 0]
    procs = [subprocess.Popen(remote.cmd(remote.b, argv) if remote else argv, cwd=ROOT, stdout=subprocess.PIPE,
                              text=True) for argv in argvs]
    for p in procs:
        assert p.stdout.readline().strip() == "ready"
    if stall and sessions > 1:
        os.kill(procs[-1].pid, signal.SIGSTOP)
    return procs


def router_rss_mb(endpoint: str, run_dir: Path, creds: Path | None = None) -> float | None:
    secure = ["--secure", str(creds)] if creds else []
    out = subprocess.run([sys.executable, "-m", "iqa.cli", "status", "--endpoint", endpoint, "--run-dir",
                          str(run_dir), "--json", *secure], capture_output=True, text=True, cwd=ROOT, check=False)
    pid = next((r["pid"] for r in json.loads(out.stdout or "[]") if r["name"] == "router"), None)
    if not pid:
        return None
    line = next(x for x in Path(f"/proc/{pid}/status").read_text().splitlines() if x.startswith("VmRSS:"))
    return round(int(line.split()[1]) / 1024, 1)


def measure(secure: bool, lockstep: bool, map_rate: float | None, listeners: int = 0, stall: bool = False,
            remote: netns.Hosts | None = None) -> dict:
    """One stack up, the route driven and measured, the stack down; `remote`: secure, listening on every
    interface, the listeners in that namespace."""
    endpoint = free_endpoint()
    secure = secure or remote is not None
    run_dir = Path(tempfile.mkdtemp(prefix="iqa-bench-"))
    env = {"IQA_MAPPING_MAP_RATE_HZ": str(map_rate)} if map_rate else {}
    env["IQA_SIM_BRIDGE_MODE"] = "lockstep" if lockstep else "realtime"
    creds = None
    listen = endpoint
    up = ["up", "--endpoint", endpoint, "--run-dir", str(run_dir)]
    if secure:
        from iqa.secure import init

        creds = run_dir / "creds"
        init(creds, [remote.addr_a] if remote else [])
        endpoint = endpoint.replace("tcp/", "tls/")
        listen = endpoint.replace("127.0.0.1", "0.0.0.0") if remote else endpoint
        up = ["up", "--secure", str(creds), "--endpoint", listen, "--run-dir", str(run_dir)]
    iqa(*up, env=env)
    crowd: list[subprocess.Popen] = []
    try:
        if listeners and remote:
            crowd = start_listeners(endpoint.replace("127.0.0.1", remote.addr_a), listeners, stall, remote, creds)
        elif listeners and not secure:
            crowd = start_listeners(endpoint, listeners, stall)
        with Bus(BusSettings(endpoint=endpoint, secure_dir=creds), "bench") as bus:
            timings = Timings(bus)
            client = StackClient(bus)
            scene = load_scene(DEFAULT_SCENE)
            client.reset()
            client.begin_task("default", "bench", pose_xyz_yaw(scene.dock.x, scene.dock.y, 0.0, scene.dock.yaw))
            t0 = time.perf_counter()
            motion = client.follow_path(ROUTE, vmax=0.3)
            client.wait_integrated(motion.end_time)
            wall = time.perf_counter() - t0
            time.sleep(1.0)  # the last maps in flight
            det, to_map = timings.latencies()
            dock = pose_xyz_yaw(scene.dock.x, scene.dock.y, 0.0, scene.dock.yaw)
            errs = [np.linalg.norm((dock @ T)[:2, 3] - timings.truth[t][:2, 3])
                    for t, T in timings.odom.items() if t in timings.truth and t > 0.05]
            return {
                "secure": secure, "mode": env["IQA_SIM_BRIDGE_MODE"], "map_rate_hz": map_rate,
                "listeners": listeners if crowd else 0, "stalled_listener": bool(crowd) and stall and listeners > 1,
                "listeners_from": "a second network namespace" if remote else "loopback",
                "router_rss_mb": router_rss_mb(endpoint, run_dir, creds),
                "route": {"sim_s": round(motion.end_time, 2), "distance_m": round(motion.distance, 2),
                          "wall_s_until_mapped": round(wall, 2), "real_time_factor": round(motion.end_time / wall, 2)},
                "frame_to_detections": percentiles(det), "frame_to_semantic_map": percentiles(to_map),
                "message_bytes": timings.sizes,
                "odometry_error_m": {"final": round(float(errs[-1]), 4), "max": round(float(max(errs)), 4),
                                     "rms": round(float(np.sqrt(np.mean(np.square(errs)))), 4), "n": len(errs)},
            }
    finally:
        for p in crowd:
            p.kill()
        iqa("down", "--endpoint", listen, "--run-dir", str(run_dir), env={})


def main() -> None:
    """Measure and print."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map-rate", type=float, default=None, help="max map rate (Hz)")
    parser.add_argument("--secure", action="store_true", help="the stack with mutual TLS, passwords and ACL")
    parser.add_argument("--lockstep", action="store_true", help="the simulation as fast as it can (lockstep)")
    parser.add_argument("--compare", action="store_true", help="plain and secure alternately, side by side")
    parser.add_argument("--rounds", type=int, default=1, help="rounds of --compare")
    parser.add_argument("--fanout", default="", help="plain stack: outside subscriber sessions on every viewer "
                        "topic, a comma-separated list of counts measured in turn (e.g. 1,8,32)")
    parser.add_argument("--stall", action="store_true", help="with --fanout: one of the sessions is stopped")
    parser.add_argument("--remote", action="store_true", help="with --fanout: the sessions join a secure stack as "
                        "the viewer from a second network namespace")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if args.fanout and args.remote:
        with netns.remote_host(f"iqaf{os.getpid() % 10000}") as hosts:
            runs = [measure(True, args.lockstep, args.map_rate, int(n), args.stall, hosts)
                    for n in args.fanout.split(",")]
    elif args.fanout:
        runs = [measure(False, args.lockstep, args.map_rate, int(n), args.stall) for n in args.fanout.split(",")]
    else:
        modes = [False, True] * args.rounds if args.compare else [args.secure]
        runs = [measure(secure, args.lockstep, args.map_rate) for secure in modes]
    report = {"command": command_line(), "machine": machine(), "runs": runs}
    print(json.dumps(report, indent=2 if args.json else None))
    os._exit(0)


if __name__ == "__main__":
    main()
