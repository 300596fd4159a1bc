"""Real-time factor of the simulation core in lockstep (as fast as possible), with and without sensors.

For each physics rate: the robot drives a loop in front of its dock while the arm holds its pose;
reports sim seconds per wall second, ms per physics step, and the per-message CDR encoding costs.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from common import command_line, machine, median_ms

from bus.rosmsg import tf_message
from schemas.registry import TopicName
from schemas.types import encode
from services.sim_bridge import messages
from services.sim_bridge.core import SimCore
from services.sim_bridge.settings import SimBridgeSettings
from world.arrangement import sample_arrangement
from world.scene import load_scene


def drive(core: SimCore) -> None:
    """Start a small square-ish path in front of the dock (restarted when it ends)."""
    x, y, yaw = core.sim.robot.base_pose()
    c, s = np.cos(yaw), np.sin(yaw)
    pts = [(x + 0.4 * c, y + 0.4 * s, yaw + 1.5), (x, y, yaw)]
    core.follow_path(np.array(pts), 0.4, 1.0, lambda _r: drive(core))


def rtf(physics_hz: float, sim_seconds: float, sensors: bool) -> dict[str, float]:
    """Real-time factor over `sim_seconds` of driving."""
    settings = SimBridgeSettings(physics_hz=physics_hz)
    if not sensors:
        settings = settings.model_copy(update={
            "laser": settings.laser.model_copy(update={"rate_hz": 1e-6}),
            "camera": settings.camera.model_copy(update={"rate_hz": 1e-6}),
        })
    scene = load_scene(settings.scene_file)
    core = SimCore(settings, scene, sample_arrangement(scene, 0))
    drive(core)
    steps = int(sim_seconds * physics_hz)
    t0 = time.perf_counter()
    for _ in range(steps):
        core.step()
    wall = time.perf_counter() - t0
    return {"rtf": round(core.time / wall, 2), "ms_per_step": round(1e3 * wall / steps, 4)}


def encode_costs(runs: int) -> dict[str, float]:
    """CDR encoding time of one message of each sensor stream (ms)."""
    settings = SimBridgeSettings()
    scene = load_scene(settings.scene_file)
    core = SimCore(settings, scene, sample_arrangement(scene, 0))
    r = core.step()
    t = r.time
    scan = messages.laser_scan(t, "laser_front_link", r.scans[TopicName.SCAN_FRONT], core.laser_spec)
    out = {"scan": median_ms(lambda: encode(scan, "sensor_msgs/msg/LaserScan"), runs)}
    for topic, msg in messages.camera_images(t, r.camera).items():
        out[topic] = median_ms(lambda msg=msg: encode(msg, "sensor_msgs/msg/Image"), runs)
    tf = tf_message(t, core.link_transforms(moving=True))
    out["tf"] = median_ms(lambda: encode(tf, "tf2_msgs/msg/TFMessage"), runs)
    return {k: round(v, 4) for k, v in out.items()}


def main() -> None:
    """Parse arguments, measure, print."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-seconds", type=float, default=10.0)
    parser.add_argument("--rates", type=float, nargs="+", default=[250.0, 500.0, 1000.0])
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    report = {"command": command_line(), "machine": machine(), "sim_seconds": args.sim_seconds, "rtf": {}}
    for hz in args.rates:
        report["rtf"][f"{hz:g}Hz"] = {"physics_only": rtf(hz, args.sim_seconds, False),
                                      "with_sensors": rtf(hz, args.sim_seconds, True)}
    report["encode_ms"] = encode_costs(50)
    print(json.dumps(report, indent=2) if args.json else _text(report))


def _text(report: dict) -> str:
    lines = [f"command: {report['command']}", f"machine: {report['machine']}"]
    for hz, row in report["rtf"].items():
        p, s = row["physics_only"], row["with_sensors"]
        lines.append(f"  {hz:>7}: physics only RTF {p['rtf']:6.2f} ({p['ms_per_step']:.3f} ms/step); "
                     f"with sensors RTF {s['rtf']:6.2f} ({s['ms_per_step']:.3f} ms/step)")
    lines.append(f"  CDR encode (ms): {report['encode_ms']}")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
