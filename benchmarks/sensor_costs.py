"""Cost of the simulated sensors in the default kitchen with an arrangement of objects.

Prints milliseconds per laser scan and per camera frame (the oracle bench's 160x120 and the robot's camera),
the ray caster's build and update costs, median of N runs, with the machine and the command. The sensors are
timed after the door-move measurement, so with a moved door in the caster's second mesh, as in an episode.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from common import command_line, machine, median_ms

from services.sim_bridge.core import SimCore
from services.sim_bridge.raycast import BatchRaycaster
from services.sim_bridge.sensors import render_rgbd, simulate_scan
from services.sim_bridge.settings import SimBridgeSettings
from world.arrangement import sample_arrangement
from world.robot import CAMERA_OPTICAL_FRAME, LASER_FRONT_LINK
from world.scene import load_scene
from world.sensors import CameraSpec


def measure(runs: int) -> dict[str, object]:
    """Time building, updating and the sensors at the robot's dock pose."""
    settings = SimBridgeSettings()
    scene = load_scene(settings.scene_file)
    core = SimCore(settings, scene, sample_arrangement(scene, 0))
    solids = core.sim.solids()
    caster = BatchRaycaster(solids)
    rng = np.random.default_rng(0)
    T_laser = core.sim.robot.frame_pose(LASER_FRONT_LINK)
    T_cam = core.sim.robot.frame_pose(CAMERA_OPTICAL_FRAME)
    door = next(iter(core.sim.hinges))
    angles = iter(range(10**9))

    def door_moved() -> None:
        core.sim.set_door_angle(door, 0.2 + 0.1 * (next(angles) % 2))
        caster.update(core.sim.solids())

    results = {
        "build_ms": median_ms(lambda: BatchRaycaster(solids), runs),
        "update_unchanged_ms": median_ms(lambda: caster.update(solids), runs),
        "update_door_moved_ms": median_ms(door_moved, runs),
    }
    results["laser_scan_1440_ms"] = median_ms(lambda: simulate_scan(caster, T_laser, core.laser_spec, rng), runs)
    for spec in {(s.width, s.height): s for s in (CameraSpec(width=160, height=120), core.camera_spec)}.values():
        key = f"camera_{spec.width}x{spec.height}_ms"
        results[key] = median_ms(lambda spec=spec: render_rgbd(caster, None, T_cam, spec), runs)
    return {
        "scene": {"name": scene.name, "solids": len(solids), "triangles": caster.num_triangles,
                  "backend": caster.backend},
        "runs": runs,
        "results_ms": {k: round(v, 3) for k, v in results.items()},
    }


def main() -> None:
    """Parse arguments, measure, print."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=50, help="timed runs per measurement (median)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    report = {"command": command_line(), "machine": machine(), **measure(args.runs)}
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"command: {report['command']}\nmachine: {report['machine']}\nscene: {report['scene']}")
    for key, value in report["results_ms"].items():
        print(f"  {key:<24} {value:8.3f} ms")


if __name__ == "__main__":
    main()
