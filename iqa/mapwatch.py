"""`iqa maps watch`: map updates from a (possibly remote) bus, printed and optionally saved as PNG."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bus.session import Bus, ReceivedSample
from schemas.registry import TopicName
from services.mapping.messages import grid_spec, semantic_layers
from world.vocabulary import CLASS_NAMES

MAP_TOPICS = (TopicName.MAP_OCCUPANCY, TopicName.MAP_SEMANTIC, TopicName.MAP_MEMORIAL)
SEEN_THRESHOLD = 0.5


@dataclass(frozen=True)
class MapUpdate:
    """One received map, summarised."""

    topic: str
    width: int
    height: int
    resolution: float
    stamp: float
    age_s: float
    bytes: int
    classes: tuple[str, ...]
    occupied_cells: int

    def line(self) -> str:
        """One printable line."""
        what = (f"occupied cells {self.occupied_cells}" if self.topic == TopicName.MAP_OCCUPANCY
                else f"classes seen: {', '.join(self.classes) or '-'}")
        return (f"{self.topic:<14} {self.width}x{self.height} @ {self.resolution:.2f} m  sim t {self.stamp:8.2f} s  "
                f"age {1e3 * self.age_s:7.1f} ms  {self.bytes / 1024:7.1f} kB  {what}")


def summarise(sample: ReceivedSample, topic: str) -> MapUpdate:
    """Summary of one map sample (age from its rmw_zenoh source timestamp)."""
    from bus.rosmsg import to_seconds
    from schemas import registry
    from schemas.types import encode

    msg = sample.msg
    age = (time.time_ns() - sample.attachment.source_timestamp) * 1e-9 if sample.attachment else float("nan")
    size = len(encode(msg, registry.topic(topic).type))
    if topic == TopicName.MAP_OCCUPANCY:
        spec = grid_spec(msg.info)
        occupied = int(np.count_nonzero(np.asarray(msg.data) >= 65))
        return MapUpdate(topic, spec.width, spec.height, spec.resolution, to_seconds(msg.header.stamp), age, size,
                         (), occupied)
    layers = semantic_layers(msg)
    seen = tuple(CLASS_NAMES[c] for c in range(1, layers.probs.shape[2])
                 if layers.probs[..., c].max(initial=0.0) > SEEN_THRESHOLD)
    return MapUpdate(topic, layers.spec.width, layers.spec.height, layers.spec.resolution, layers.stamp, age, size,
                     seen, 0)


def save_png(sample: ReceivedSample, topic: str, folder: Path, index: int) -> Path:
    """Write a picture of a map sample."""
    from iqa.mapviz import class_layers_png, occupancy_png

    name = topic.replace("/", "_")
    if topic == TopicName.MAP_OCCUPANCY:
        spec = grid_spec(sample.msg.info)
        return occupancy_png(np.asarray(sample.msg.data), spec, folder / f"{name}_{index:04d}.png")
    layers = semantic_layers(sample.msg)
    classes = [c for c in range(1, layers.probs.shape[2]) if layers.probs[..., c].max(initial=0.0) > 0.0][:6]
    return class_layers_png([layers.probs[..., c] for c in classes] or [layers.coverage.astype(float)],
                            [CLASS_NAMES[c] for c in classes] or ["coverage"], layers.spec,
                            folder / f"{name}_{index:04d}.png", suptitle=f"{topic} t={layers.stamp:.1f}s")


def watch(bus: Bus, on_update: Callable[[MapUpdate], None], count: int, timeout: float,
          png_dir: Path | None = None, topics: tuple[str, ...] = MAP_TOPICS) -> list[MapUpdate]:
    """Receive map updates until `count` arrived (0 = until timeout); returns them."""
    got: list[MapUpdate] = []
    done = threading.Event()
    lock = threading.Lock()

    def handler(topic: str) -> Callable[[ReceivedSample], None]:
        def on(sample: ReceivedSample) -> None:
            update = summarise(sample, topic)
            with lock:
                got.append(update)
                index = len(got)
            if png_dir is not None:
                save_png(sample, topic, png_dir, index)
            on_update(update)
            if count and index >= count:
                done.set()
        return on

    subs: list[Any] = [bus.subscribe(t, handler(t)) for t in topics]
    done.wait(timeout)
    for sub in subs:
        sub.close()
    return got
