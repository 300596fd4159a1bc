"""Cost of one detector training step, float32 against the bfloat16 forward pass.

Builds the shipped weights' network (the camera's resolution through the pre-stem, stride-2 heads with
detail features, head depth 3: what `iqa train detector` trains by default) and times `training_step` on a
random batch with plausible targets (median of N steps after warm-up), in float32 and with the bfloat16
forward pass; prints milliseconds per step and per frame and the ratio.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace

import numpy as np
import torch
from common import command_line, machine, median_ms

from iqa.training.train import Batch, TrainSettings, training_step
from services.perception.learned.model import DetectorNet, ModelConfig, padded_size
from services.perception.learned.weights import DEFAULT_WEIGHTS, load_weights
from services.sim_bridge.settings import SimBridgeSettings


def random_batch(config: ModelConfig, height: int, width: int, size: int, seed: int = 0) -> Batch:
    """Inputs and targets of the network's shapes: a few positive cells with boxes, random pixel classes."""
    rng = np.random.default_rng(seed)
    hp, wp = padded_size(height, width, config.input_multiple)
    gh, gw = hp // config.head_stride, wp // config.head_stride
    cls = np.full((size, gh, gw), -1, dtype=np.int64)
    cls[:, rng.integers(0, gh, 20), rng.integers(0, gw, 20)] = rng.integers(0, config.num_classes, 20)
    box = np.tile(np.array([0.0, 0.0, 16.0, 16.0], dtype=np.float32), (size, gh, gw, 1))
    pix = rng.integers(0, config.num_seg_classes, (size, hp, wp)).astype(np.uint8)
    x = rng.standard_normal((size, config.in_channels, hp, wp)).astype(np.float32)
    return torch.from_numpy(x), torch.from_numpy(cls), torch.from_numpy(box), torch.from_numpy(pix)


def measure(batch: int, runs: int, threads: int) -> dict[str, object]:
    """Milliseconds per training step in float32 and bfloat16."""
    torch.set_num_threads(threads)
    camera = SimBridgeSettings().camera
    config = load_weights(DEFAULT_WEIGHTS)[0].config
    data = random_batch(config, camera.height, camera.width, batch)
    results = {}
    for name, bf16 in (("float32", False), ("bfloat16", True)):
        torch.manual_seed(0)
        net = DetectorNet(config).train()
        opt = torch.optim.AdamW(net.parameters(), lr=1e-4)
        s = replace(TrainSettings(), bf16=bf16, iou_aware=True)
        results[name] = median_ms(lambda net=net, opt=opt, s=s: training_step(net, opt, data, s), runs, warmup=2)
    return {"camera": f"{camera.width}x{camera.height}", "batch": batch, "threads": threads, "runs": runs,
            "step_ms": {k: round(v, 1) for k, v in results.items()},
            "frame_ms": {k: round(v / batch, 2) for k, v in results.items()},
            "bfloat16_share": round(results["bfloat16"] / results["float32"], 3)}


def main() -> None:
    """Parse arguments, measure, print."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--runs", type=int, default=5, help="timed steps per precision (median)")
    parser.add_argument("--threads", type=int, default=2, help="torch threads")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    report = {"command": command_line(), "machine": machine(("torch", "numpy")),
              **measure(args.batch, args.runs, args.threads)}
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"command: {report['command']}\nmachine: {report['machine']}")
    print(f"camera {report['camera']}, batch {report['batch']}, {report['threads']} thread(s)")
    for name in ("float32", "bfloat16"):
        print(f"  {name:<9} {report['step_ms'][name]:8.1f} ms per step, {report['frame_ms'][name]:6.2f} ms per frame")
    print(f"  bfloat16 / float32: {report['bfloat16_share']}")


if __name__ == "__main__":
    main()
