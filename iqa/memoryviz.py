"""Pictures of a home's memory: a class's memorial map after each task (like the thesis's Tables 3-1/3-2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from iqa.mapviz import class_layers_png
from services.mapping.memory import MemorialMap
from services.mapping.store import MemoryStore
from world.scene import Scene
from world.vocabulary import class_id


def memorial_sequence_png(store_path: Path, home: str, cls: str, lam: float, out: Path, decay: str = "uniform",
                          last: int = 6, scene: Scene | None = None) -> Path:
    """The memorial map of `cls` after each of the home's last `last` tasks, one panel each, over the home's layout
    when `scene` is given."""
    store = MemoryStore(store_path)
    h = store.home(home)
    c = class_id(cls)
    memory = MemorialMap.empty(h.map_shape, lam, decay)
    layers, titles = [], []
    for rec in store.iter_tasks(home):
        memory.add(rec.probs, rec.coverage)
        layers.append(memory.value()[..., c])
        titles.append(f"after task {rec.seq}")
    if not layers:
        raise ValueError(f"home {home!r} in {store_path} has no finished task yet")
    shown = layers[-last:]
    top = max(float(np.max(layer)) for layer in shown)
    vmax = min(1.0, max(0.05, float(np.ceil(top * 20) / 20)))  # the scale the maps reach, so a faint place shows
    return class_layers_png(shown, titles[-last:], h.spec, out, scene=scene, vmax=vmax,
                            suptitle=f"memorial map of {cls!r} in {home!r}, λ = {lam:g} ({decay} decay)")
