"""Cost of the learned detector per camera frame on one CPU core, beside the oracle.

Renders one frame of the default kitchen with an arrangement (the bridge's camera resolution) and
times the network alone, boxes and pixel classes (`predict`), and the whole detector with the 3D
evidence (`detect`), median of N runs with torch on one thread; prints frames per second.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from common import command_line, machine, median_ms

from services.perception.detector import OracleDetector
from services.perception.learned.detector import LearnedDetector
from services.perception.learned.weights import DEFAULT_WEIGHTS
from services.sim_bridge.core import SimCore
from services.sim_bridge.sensors import render_rgbd
from services.sim_bridge.settings import SimBridgeSettings
from world.arrangement import sample_arrangement
from world.detection import CameraImages
from world.robot import CAMERA_OPTICAL_FRAME
from world.scene import load_scene
from world.sensors import intrinsics


def measure(weights: Path, runs: int, threads: int, bf16: bool = False) -> dict[str, object]:
    """Time the detector's stages on one rendered frame."""
    settings = SimBridgeSettings()
    scene = load_scene(settings.scene_file)
    core = SimCore(settings, scene, sample_arrangement(scene, 0))
    core.sim.robot.set_base_pose(0.9, 1.75, 0.0)
    T = core.sim.robot.frame_pose(CAMERA_OPTICAL_FRAME)
    frame = render_rgbd(core.caster, None, T, core.camera_spec)
    images = CameraImages(frame.color, frame.depth, frame.labels)
    K = intrinsics(core.camera_spec)
    det = LearnedDetector.load(weights, threads=threads, bf16=bf16)
    torch.set_num_threads(threads)
    x = det.network_input(frame.color, frame.depth)
    with torch.inference_mode():
        net_ms = median_ms(lambda: det.inference_net(x), runs)
    results = {
        "network_ms": net_ms,
        "predict_ms": median_ms(lambda: det.predict(frame.color, frame.depth), runs),
        "detect_ms": median_ms(lambda: det.detect(images, K, T), runs),
        "oracle_detect_ms": median_ms(lambda: OracleDetector().detect(images, K, T), runs),
    }
    params = sum(p.numel() for p in det.net.parameters())
    return {
        "camera": f"{core.camera_spec.width}x{core.camera_spec.height}", "threads": threads, "bf16": bf16,
        "runs": runs, "parameters": params, "weights": str(weights), "weights_bytes": weights.stat().st_size,
        "detections": len(det.detect(images, K, T)),
        "results_ms": {k: round(v, 2) for k, v in results.items()},
        "detect_fps": round(1000.0 / results["detect_ms"], 1),
    }


def main() -> None:
    """Parse arguments, measure, print."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS)
    parser.add_argument("--runs", type=int, default=100, help="timed runs per measurement (median)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--bf16", action="store_true", help="the network in bfloat16 (perception.bf16)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    np.random.seed(0)
    report = {"command": command_line(), "machine": machine(("torch", "numpy")), **measure(args.weights, args.runs,
                                                                                          args.threads, args.bf16)}
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"command: {report['command']}\nmachine: {report['machine']}")
    precision = "bfloat16" if report["bf16"] else "float32"
    print(f"camera {report['camera']}, {report['threads']} thread(s) in {precision}, {report['parameters']} "
          f"parameters, {report['weights_bytes'] / 1e6:.2f} MB weights, {report['detections']} detections")
    for key, value in report["results_ms"].items():
        print(f"  {key:<18} {value:8.2f} ms")
    print(f"  learned detector: {report['detect_fps']} frames per second")


if __name__ == "__main__":
    main()
