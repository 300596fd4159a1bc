"""The sim_bridge process in lockstep mode over the bus: real-time factor and stream delivery.

Starts a router and the sim_bridge (a separate process), drives the base along a path through the
base/follow_path service, and reports sim seconds per wall second of the command together with how
many laser scans and camera frames a subscriber in this process received against how many were due.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import zenoh
from common import command_line, machine

from bus.liveliness import TokenWatch
from bus.paths import path_msg
from bus.rosmsg import to_seconds
from bus.session import Bus, session_config
from bus.settings import BusSettings
from schemas import registry
from schemas.registry import ServiceName, TopicName
from schemas.types import new
from services.sim_bridge.settings import SimBridgeSettings
from world.scene import load_scene

ROOT = Path(__file__).resolve().parents[1]


def free_endpoint() -> str:
    """A loopback endpoint with a free port."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def main() -> None:
    """Measure and print."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--distance", type=float, default=1.0, help="metres forward and back")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    settings = BusSettings(endpoint=free_endpoint())
    router = zenoh.open(session_config(settings, router=True))
    env = {**os.environ, "IQA_BUS_ENDPOINT": settings.endpoint, "IQA_SIM_BRIDGE_MODE": "lockstep",
           "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "services.sim_bridge"], env=env, cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    counts = {TopicName.SCAN_FRONT: 0, TopicName.CAMERA_COLOR: 0}
    lock = threading.Lock()
    try:
        with Bus(settings, "bench") as bus:
            watch = TokenWatch(bus, ["sim_bridge"])
            if watch.wait_all(60):
                raise SystemExit("sim_bridge did not come up")
            for topic in counts:
                def count(_s, topic=topic) -> None:
                    with lock:
                        counts[topic] += 1
                bus.subscribe(topic, count)
            scene = load_scene(SimBridgeSettings().scene_file)
            x, y, yaw = scene.dock.x, scene.dock.y, scene.dock.yaw
            fwd = (x + args.distance * np.cos(yaw), y + args.distance * np.sin(yaw), yaw)
            req = new(f"{registry.FOLLOW_PATH}_Request", path=path_msg([fwd, (x, y, yaw)]),
                      max_linear_speed=0.5, max_angular_speed=1.5)
            t0 = time.perf_counter()
            resp = bus.call(ServiceName.FOLLOW_PATH, req, timeout=300)
            wall = time.perf_counter() - t0
            time.sleep(0.5)  # let the last samples in flight arrive before counting
            sim = to_seconds(resp.end_time)
            s = SimBridgeSettings()
            report = {
                "command": command_line(), "machine": machine(), "success": resp.success,
                "sim_seconds": round(sim, 3), "wall_seconds": round(wall, 3), "rtf": round(sim / wall, 2),
                "scans_received": counts[TopicName.SCAN_FRONT], "scans_due": int(sim * s.laser.rate_hz),
                "frames_received": counts[TopicName.CAMERA_COLOR], "frames_due": int(sim * s.camera.rate_hz),
            }
            watch.close()
    finally:
        proc.terminate()
        proc.wait(10)
        router.close()
    print(json.dumps(report, indent=None if not args.json else 2))
    os._exit(0)


if __name__ == "__main__":
    main()
