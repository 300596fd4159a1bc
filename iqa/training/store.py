"""The detector's frame sets on disk: one compressed shard per home and a versioned manifest.

A frame set folder holds `manifest.json` (format, version, the seed and settings that made it, and per
shard its home, split, frame count and SHA-256) and `<split>/<home>.npz` shards with `color` (N,H,W,3)
uint8, `depth` (N,H,W) uint16 millimetres (0: no depth) and `labels` (N,H,W) uint16 instance labels.
"""

from __future__ import annotations

import hashlib
import json
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from iqa.evaluation.dataset import generate_dataset
from iqa.training.frames import FrameSettings, RenderedFrame, camera_spec, render_home
from world.kitchen import generate_kitchen
from world.versioned import dump_versioned, parse_versioned

FRAMES_FORMAT = "memorial-iqa/detector-frames"
FRAMES_VERSION = 1
MANIFEST = "manifest.json"
SPLITS = ("train", "val")


class FramesError(ValueError):
    """A frame set that is missing, malformed or does not match its manifest."""


class Shard(BaseModel):
    """One home's frames."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    home: str
    split: str
    frames: int = Field(ge=0)
    path: str
    sha256: str


class Manifest(BaseModel):
    """What a frame set holds and how it was made."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    seed: int
    height: int
    width: int
    settings: dict[str, float | int | bool]
    shards: tuple[Shard, ...]

    def fingerprint(self) -> str:
        """A short hash of the manifest (ties weights to the frames they were trained on)."""
        text = json.dumps(dump_versioned(self, FRAMES_FORMAT, FRAMES_VERSION), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:12]


@dataclass(frozen=True)
class FrameArrays:
    """Frames of one split, stacked: color (N,H,W,3) uint8, depth (N,H,W) float32 m (NaN: none), labels."""

    color: np.ndarray
    depth: np.ndarray
    labels: np.ndarray

    def __len__(self) -> int:
        return len(self.color)

    def subsampled(self, step: int) -> FrameArrays:
        """Every `step`-th row and column: what a camera of 1/step the resolution sees of the same scenes."""
        if step == 1:
            return self
        return FrameArrays(*(np.ascontiguousarray(a[:, step // 2::step, step // 2::step])
                             for a in (self.color, self.depth, self.labels)))


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def depth_to_mm(depth: np.ndarray) -> np.ndarray:
    """Depth in metres (NaN: none) as uint16 millimetres (0: none)."""
    mm = np.where(np.isfinite(depth), np.round(depth * 1000.0), 0.0)
    return np.clip(mm, 0, 65535).astype(np.uint16)


def depth_from_mm(mm: np.ndarray) -> np.ndarray:
    """uint16 millimetres (0: none) as float32 metres (NaN: none)."""
    return np.where(mm > 0, mm.astype(np.float32) / 1000.0, np.float32(np.nan)).astype(np.float32)


def write_shard(path: Path, frames: list[RenderedFrame]) -> None:
    """Write one home's frames (atomically: a temporary file renamed into place)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, color=np.stack([f.color for f in frames]),
                        depth=np.stack([depth_to_mm(f.depth) for f in frames]),
                        labels=np.stack([f.labels for f in frames]))
    os.replace(tmp, path)


def _render_shard(job: tuple[str, str, int, int, FrameSettings, str]) -> Shard:
    """Render and write one home's shard (a worker process's unit of work)."""
    name, split, kitchen_seed, seed, settings, root = job
    scene = generate_kitchen(kitchen_seed, name)
    rel = f"{split}/{name}.npz"
    path = Path(root) / rel
    write_shard(path, list(render_home(scene, seed, settings)))
    return Shard(home=name, split=split, frames=settings.frames, path=rel, sha256=_sha256(path))


def generate_frames(root: str | Path, seed: int = 0, train_homes: int = 25, val_homes: int = 5,
                    settings: FrameSettings | None = None, val_frames: int | None = None,
                    workers: int = 2, splits: tuple[str, ...] = SPLITS) -> Manifest:
    """Render a frame set from the evaluation dataset's homes: its training homes train, its test homes validate."""
    root = Path(root)
    settings = settings or FrameSettings()
    spec = camera_spec()
    homes = generate_dataset(seed, train_homes, val_homes, tasks_per_home=1).homes
    # validation frames are all varied (their simulator-appearance twins are a frame set of their own)
    val_settings = FrameSettings(**{**asdict(settings), "frames": val_frames or settings.frames, "sim_share": 0.0})
    jobs = [(h.name, "train" if h.split == "train" else "val", h.seed, seed * 100_003 + i,
             settings if h.split == "train" else val_settings, str(root)) for i, h in enumerate(homes)]
    jobs = [j for j in jobs if j[1] in splits]
    if workers > 1:
        with ProcessPoolExecutor(workers) as pool:
            shards = tuple(pool.map(_render_shard, jobs))
    else:
        shards = tuple(_render_shard(j) for j in jobs)
    manifest = Manifest(seed=seed, height=spec.height, width=spec.width, settings=asdict(settings), shards=shards)
    (root / MANIFEST).write_text(json.dumps(dump_versioned(manifest, FRAMES_FORMAT, FRAMES_VERSION), indent=1))
    return manifest


def load_manifest(root: str | Path) -> Manifest:
    """The manifest of a frame set; FramesError if missing or malformed."""
    path = Path(root) / MANIFEST
    try:
        d = json.loads(path.read_text())
    except FileNotFoundError:
        raise FramesError(f"{path}: no frame set here (make one with `iqa train detector`)") from None
    except json.JSONDecodeError as e:
        raise FramesError(f"{path}: not JSON: {e}") from None
    return parse_versioned(d, Manifest, FRAMES_FORMAT, FRAMES_VERSION, str(path), FramesError)


def load_frames(root: str | Path, split: str, verify: bool = True) -> FrameArrays:
    """All frames of a split, checked against the manifest's hashes and shapes."""
    if split not in SPLITS:
        raise FramesError(f"unknown split {split!r}; known: {', '.join(SPLITS)}")
    root = Path(root)
    manifest = load_manifest(root)
    parts: dict[str, list[np.ndarray]] = {"color": [], "depth": [], "labels": []}
    for shard in (s for s in manifest.shards if s.split == split):
        path = root / shard.path
        if not path.exists():
            raise FramesError(f"{path}: shard listed in the manifest is missing")
        if verify and _sha256(path) != shard.sha256:
            raise FramesError(f"{path}: contents differ from the manifest (SHA-256 mismatch)")
        with np.load(path) as z:
            arrays = {k: z[k] for k in parts}
        if len(arrays["color"]) != shard.frames or arrays["color"].shape[1:3] != (manifest.height, manifest.width):
            raise FramesError(f"{path}: {arrays['color'].shape} does not match the manifest")
        for k in parts:
            parts[k].append(arrays[k])
    if not parts["color"]:
        raise FramesError(f"{root}: no {split} frames")
    return FrameArrays(np.concatenate(parts["color"]), depth_from_mm(np.concatenate(parts["depth"])),
                       np.concatenate(parts["labels"]))
