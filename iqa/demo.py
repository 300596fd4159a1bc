"""`iqa demo`: start the stack, drive the robot a short route while recording, stop the stack.

This is the foundation's demo: it shows the simulated robot streaming over the bus under the
process manager. Question answering replaces the route once the planner has its job.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from iqa import launch
from iqa.bus import Bus
from iqa.paths import path_msg
from iqa.record import Recorder
from iqa.rosmsg import pose_matrix, to_seconds, yaw_of
from iqa.settings import BusSettings
from schemas import registry
from schemas.types import new


@dataclass
class DemoReport:
    """What the demo did."""

    recording: Path
    counts: dict[str, int]
    route_ok: bool
    route_message: str
    distance: float
    sim_seconds: float
    wall_seconds: float


def dock_pose(bus: Bus, timeout: float = 10.0) -> tuple[float, float, float]:
    """The robot's pose from sim truth (evaluation-side knowledge, used only to pick a route)."""
    got: list = []
    ready = threading.Event()

    def on_truth(sample) -> None:
        got.append(sample.msg)
        ready.set()

    sub = bus.subscribe("sim/truth", on_truth)
    if not ready.wait(timeout):
        raise RuntimeError("no sim/truth message: is sim_bridge up?")
    sub.close()
    T = pose_matrix(got[0].robot_pose)
    return float(T[0, 3]), float(T[1, 3]), yaw_of(T)


def route_from(x: float, y: float, yaw: float, reach: float = 0.8) -> list[tuple[float, float, float]]:
    """Forward, turn, come back and face the original heading."""
    fx, fy = x + reach * math.cos(yaw), y + reach * math.sin(yaw)
    return [(fx, fy, yaw + math.pi / 2), (fx, fy, yaw + math.pi), (x, y, yaw)]


def run_demo(settings: BusSettings, out_dir: Path, run_dir: Path) -> DemoReport:
    """Bring the stack up, drive and record, bring it down (also on failure)."""
    stack = launch.load_stack()
    out_dir.mkdir(parents=True, exist_ok=True)
    launch.start(stack, settings, run_dir)
    sup = launch.Supervisor(run_dir)
    try:
        with Bus(settings, "iqa-demo") as bus:
            watch = launch.TokenWatch(bus, stack.services)
            missing = watch.wait_all(90)
            watch.close()
            if missing:
                raise launch.LaunchError(f"not up: {', '.join(sorted(missing))} (logs in {run_dir})")
            recording = out_dir / "demo.rrd"
            recorder = Recorder(bus, recording)
            x, y, yaw = dock_pose(bus)
            req = new(f"{registry.FOLLOW_PATH}_Request", path=path_msg(route_from(x, y, yaw)),
                      max_linear_speed=0.4, max_angular_speed=1.2)
            t0 = time.perf_counter()
            resp = bus.call("base/follow_path", req, timeout=120)
            wall = time.perf_counter() - t0
            counts = recorder.close()
    finally:
        sup.shutdown()
    return DemoReport(recording, counts, resp.success, resp.message, resp.distance_travelled,
                      to_seconds(resp.end_time), wall)
