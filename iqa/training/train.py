"""Training of the detector: seeded, resumable at epoch boundaries, the best validation mAP kept.

The frame set's training homes train, its validation homes (never seen in training) select the
epoch. Batches are drawn from an order fixed by (seed, epoch), so a resumed run continues exactly.
Augmentation: horizontal flips and a per-image color gain and offset on top of the rendered variation.
The forward pass runs in bfloat16 by default (CPU autocast: a step costs half where the CPU has AVX512-BF16);
weights, optimiser, loss and validation stay in float32.
With `ema` set, an exponential moving average of the weights (batch-norm statistics included) is what is
validated and kept, the training weights go on as before.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from torch.optim.swa_utils import AveragedModel

from iqa.training.evaluate import EvalReport, evaluate
from iqa.training.loss import detection_loss
from iqa.training.sources import code_version
from iqa.training.store import FrameArrays, load_frames, load_manifest
from iqa.training.targets import cell_targets, ground_truth, pixel_classes
from services.perception.learned.detector import LearnedDetector
from services.perception.learned.model import DetectorNet, ModelConfig, padded_size
from services.perception.learned.preprocess import input_array
from services.perception.learned.weights import load_weights, save_weights

CHECKPOINT = "checkpoint.pt"
BEST = "detector.pt"
HISTORY = "history.json"
MIN_LR_SHARE = 0.05
EMA_RAMP_STEPS = 500  # the average's decay grows to its setting over about this many steps
Batch = tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]  # inputs, cell classes, cell boxes, pixels


@dataclass(frozen=True)
class TrainSettings:
    """How the detector is trained."""

    epochs: int = 13
    batch: int = 32
    lr: float = 6e-3
    weight_decay: float = 5e-4
    warmup_steps: int = 300
    seed: int = 0
    threads: int = 2
    width: int = 16
    stride: int = 4  # grid of the box heads in trunk pixels (2: finer, for cutlery and eggs)
    input_scale: int = 1  # 2: frames at twice the trunk's resolution, through a stride-2 pre-stem
    flip: bool = True
    photometric: float = 0.15
    score_threshold: float = 0.35
    max_train_frames: int | None = None
    max_val_frames: int | None = None
    init: str | None = None  # weights file the network starts from (fine-tuning); None: random
    iou_aware: bool = False  # a positive cell's score target is its box's IoU with the true box
    detail: bool = False  # the stride-2 grid also takes the pre-stem's features (ModelConfig.detail)
    head_depth: int = 1  # 3x3 convolutions per box head branch (ModelConfig.head_depth)
    ema: float = 0.0  # decay of an exponential moving average of the weights, validated and kept; 0: off
    bf16: bool = True  # the network's forward pass in bfloat16 (CPU autocast; the loss and the weights in float32)
    val_every: int = 2  # validate every N-th epoch and the last (the best validated epoch is kept)


@dataclass
class TrainingData:
    """Frames with their precomputed targets."""

    frames: FrameArrays
    cell_cls: np.ndarray  # (N,gh,gw) int8
    cell_box: np.ndarray  # (N,gh,gw,4) float32
    pixels: np.ndarray  # (N,Hp,Wp) uint8
    multiple: int  # the network's input multiple the targets are padded to

    def __len__(self) -> int:
        return len(self.frames)


@dataclass
class TrainState:
    """Where a run stands."""

    epoch: int = 0
    step: int = 0
    best_map: float = -1.0
    history: list[dict[str, float | None]] = field(default_factory=list)


def prepare(frames: FrameArrays, config: ModelConfig) -> TrainingData:
    """Targets of every frame on the head grid of the network `config`."""
    m = config.input_multiple
    hp, wp = padded_size(*frames.depth.shape[1:], m)
    cls, box = zip(*(cell_targets(ground_truth(lab), (hp, wp), config.head_stride) for lab in frames.labels),
                   strict=True)
    return TrainingData(frames, np.stack(cls).astype(np.int8), np.stack(box),
                        np.stack([pixel_classes(lab, m) for lab in frames.labels]), m)


def _subset(frames: FrameArrays, n: int | None) -> FrameArrays:
    """The first n frames (all if None)."""
    return frames if n is None else FrameArrays(frames.color[:n], frames.depth[:n], frames.labels[:n])


def batch_tensors(data: TrainingData, idx: np.ndarray, rng: np.random.Generator, s: TrainSettings) -> Batch:
    """Inputs and targets of a batch, augmented."""
    f = data.frames
    x = np.stack([input_array(f.color[i], f.depth[i], data.multiple) for i in idx])
    cls, box, pix = data.cell_cls[idx].astype(np.int64), data.cell_box[idx].copy(), data.pixels[idx]
    h, w = f.depth.shape[1:]
    x[:, :3, :h] = x[:, :3, :h] * rng.uniform(1 - s.photometric, 1 + s.photometric, (len(idx), 3, 1, 1)) \
        + rng.uniform(-s.photometric, s.photometric, (len(idx), 1, 1, 1)) / 0.25
    if s.flip:
        flip = rng.random(len(idx)) < 0.5
        x[flip] = x[flip][..., ::-1]
        pix = pix.copy()
        pix[flip] = pix[flip][..., ::-1]
        cls[flip] = cls[flip][..., ::-1]
        fb = box[flip][:, :, ::-1]
        wp = x.shape[-1]
        box[flip] = np.stack([wp - fb[..., 2], fb[..., 1], wp - fb[..., 0], fb[..., 3]], axis=-1)
    return (torch.from_numpy(np.ascontiguousarray(x)), torch.from_numpy(np.ascontiguousarray(cls)),
            torch.from_numpy(np.ascontiguousarray(box)), torch.from_numpy(np.ascontiguousarray(pix)))


def _schedule(s: TrainSettings, steps_per_epoch: int) -> Callable[[int], float]:
    """Learning-rate factor per step: linear warm-up, cosine decay to MIN_LR_SHARE."""
    total = max(s.epochs * steps_per_epoch, 1)

    def factor(step: int) -> float:
        if step < s.warmup_steps:
            return (step + 1) / s.warmup_steps
        t = min((step - s.warmup_steps) / max(total - s.warmup_steps, 1), 1.0)
        return MIN_LR_SHARE + (1 - MIN_LR_SHARE) * 0.5 * (1 + np.cos(np.pi * t))

    return factor


def _moving_average(decay: float) -> Callable[[list[torch.Tensor], list[torch.Tensor], torch.Tensor], None]:
    """Update of an exponential moving average whose decay ramps up from 0 (so early weights fade fast);
    integer buffers (batch-norm counters) are copied."""

    def update(averaged: list[torch.Tensor], current: list[torch.Tensor], n: torch.Tensor) -> None:
        d = decay * (1 - math.exp(-float(n) / EMA_RAMP_STEPS))
        for a, c in zip(averaged, current, strict=True):
            if a.is_floating_point():
                a.lerp_(c, 1 - d)
            else:
                a.copy_(c)

    return update


def training_step(net: DetectorNet, opt: torch.optim.Optimizer, batch: Batch, s: TrainSettings
                  ) -> dict[str, torch.Tensor]:
    """One optimiser step on a batch (inputs, cell classes, cell boxes, pixel classes): the forward pass in
    bfloat16 if `s.bf16`, the loss in float32, gradients clipped at 10; the losses."""
    x, cls, box, pix = batch
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=s.bf16):
        logits, distances, seg = net(x)
    losses = detection_loss((logits.float(), distances.float(), seg.float()), cls, box, pix, s.iou_aware)
    opt.zero_grad(set_to_none=True)
    losses["total"].backward()
    torch.nn.utils.clip_grad_norm_(net.parameters(), 10.0)
    opt.step()
    return losses


def validate(net: DetectorNet, frames: FrameArrays, s: TrainSettings) -> EvalReport:
    """Validation scores of the network in its current state."""
    net.eval()
    det = LearnedDetector(net, score_threshold=s.score_threshold, threads=s.threads)
    report = evaluate(det.predict, frames, s.score_threshold)
    net.train()
    return report


def _grown(old: torch.Tensor, new: torch.Tensor) -> torch.Tensor | None:
    """A convolution that gained input channels: its old weights for the old ones, zeros for the new (so the
    network starts computing what it did); None if the shapes differ otherwise."""
    if old.ndim != 4 or old.shape[0] != new.shape[0] or old.shape[2:] != new.shape[2:] or old.shape[1] > new.shape[1]:
        return None
    grown = torch.zeros_like(new)
    grown[:, :old.shape[1]] = old
    return grown


def _initialise(net: DetectorNet, path: str) -> dict[str, object]:
    """Load a weights file into the network; the provenance it brings along. The configurations must match
    but for the input scale, the detail features and the head depth: weights of a network without the pre-stem
    start one with it (every layer but the new pre-stem and the stem, whose input it changes); a layer that
    gained input channels (the detail features) starts with its old weights and zeros for the new channels, and
    added residual head layers start as the identity, so the network starts where the weights left it."""
    start, provenance = load_weights(path)
    grows = {"input_scale": net.config.input_scale, "detail": net.config.detail, "head_depth": net.config.head_depth}
    if replace(start.config, **grows) != net.config:
        raise ValueError(f"{path}: weights of {start.config}, not {net.config}: train with its width and stride")
    own = net.state_dict()
    taken, grown = {}, []
    for k, v in start.state_dict().items():
        if k not in own or (start.config.input_scale != net.config.input_scale and k.startswith("stem.")):
            continue
        if own[k].shape == v.shape:
            taken[k] = v
        elif (g := _grown(v, own[k])) is not None:
            taken[k] = g
            grown.append(_layer(k))
    net.load_state_dict({**own, **taken})
    origin: dict[str, object] = {k: provenance.get(k) for k in ("frames", "code", "epoch", "val_map50")}
    fresh = sorted({_layer(k) for k in own if k not in taken})
    return {**origin, **({"new_layers": fresh} if fresh else {}),
            **({"grown_layers": sorted(set(grown))} if grown else {})}


def _layer(key: str) -> str:
    """The layer a state-dict key belongs to: its module ("top2"), or its head's residual block ("box.r1")."""
    parts = key.split(".")
    return ".".join(parts[:2]) if len(parts) > 2 and parts[1].startswith("r") else parts[0]


def train(frames_dir: str | Path, out_dir: str | Path, s: TrainSettings = TrainSettings(), resume: bool = False,
          on_step: Callable[[int, int, int, float], None] | None = None,
          on_epoch: Callable[[dict[str, float | None]], None] | None = None) -> Path:
    """Train on a frame set; returns the path of the best weights. `on_step(epoch, step, steps, loss)`."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(s.seed)
    torch.set_num_threads(s.threads)
    manifest = load_manifest(frames_dir)
    net = DetectorNet(ModelConfig(width=s.width, stride=s.stride, input_scale=s.input_scale, detail=s.detail,
                                  head_depth=s.head_depth)).to(memory_format=torch.channels_last)  # faster on CPU
    data = prepare(_subset(load_frames(frames_dir, "train"), s.max_train_frames), net.config)
    val = _subset(load_frames(frames_dir, "val"), s.max_val_frames)
    start = _initialise(net, s.init) if s.init else None
    decay = [p for n, p in net.named_parameters() if p.ndim > 1]
    other = [p for n, p in net.named_parameters() if p.ndim <= 1]
    opt = torch.optim.AdamW([{"params": decay, "weight_decay": s.weight_decay}, {"params": other, "weight_decay": 0}],
                            lr=s.lr)
    steps = max(len(data) // s.batch, 1)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, _schedule(s, steps))
    average = AveragedModel(net, multi_avg_fn=_moving_average(s.ema), use_buffers=True) if s.ema > 0 else None
    state = TrainState()
    ckpt = out / CHECKPOINT
    if resume and ckpt.exists():
        blob = torch.load(ckpt, map_location="cpu", weights_only=False)
        if blob["settings"] != asdict(s) or blob["frames"] != manifest.fingerprint():
            raise ValueError(f"{ckpt}: made with other settings or frames; start afresh without --resume")
        net.load_state_dict(blob["model"])
        opt.load_state_dict(blob["optimizer"])
        sched.load_state_dict(blob["scheduler"])
        if average is not None:
            average.load_state_dict(blob["average"])
        state = TrainState(**blob["state"])
    provenance = {"frames": manifest.fingerprint(), "frames_seed": manifest.seed, "code": code_version(),
                  "frame_size": [manifest.height, manifest.width],
                  "train": asdict(s), **({"init": start} if start else {})}
    net.train()
    while state.epoch < s.epochs:
        rng = np.random.default_rng([s.seed, state.epoch])
        order = rng.permutation(len(data))
        t0, total = time.perf_counter(), 0.0
        for b in range(steps):
            losses = training_step(net, opt, batch_tensors(data, order[b * s.batch:(b + 1) * s.batch], rng, s), s)
            sched.step()
            if average is not None:
                average.update_parameters(net)
            state.step += 1
            total += float(losses["total"].detach())
            if on_step is not None:
                on_step(state.epoch, b + 1, steps, float(losses["total"].detach()))
        kept = net if average is None else average.module
        state.epoch += 1
        row: dict[str, float | None] = {"epoch": state.epoch, "loss": total / steps, "val_map50": None}
        if state.epoch % s.val_every == 0 or state.epoch == s.epochs:
            row["val_map50"] = score = validate(kept, val, s).map50
            if score > state.best_map:
                state.best_map = score
                save_weights(out / BEST, kept, {**provenance, "epoch": state.epoch, "val_map50": score})
        row["seconds"] = time.perf_counter() - t0
        state.history.append(row)
        torch.save({"model": net.state_dict(), "optimizer": opt.state_dict(), "scheduler": sched.state_dict(),
                    "state": asdict(state), "settings": asdict(s), "frames": manifest.fingerprint(),
                    **({"average": average.state_dict()} if average is not None else {})}, ckpt)
        (out / HISTORY).write_text(json.dumps(state.history, indent=1))
        if on_epoch is not None:
            on_epoch(row)
    return out / BEST
