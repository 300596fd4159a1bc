"""Pictures of a home's memory: a class's memorial map after each task (like the thesis's Tables 3-1/3-2)."""

from __future__ import annotations

from pathlib import Path

from iqa.mapviz import class_layers_png
from services.mapping.memory import MemorialMap
from services.mapping.store import MemoryStore
from world.vocabulary import class_id


def memorial_sequence_png(store_path: Path, home: str, cls: str, lam: float, out: Path, decay: str = "uniform",
                          last: int = 6) -> Path:
    """The memorial map of `cls` after each of the home's last `last` tasks, as one row of pictures."""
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
    return class_layers_png(layers[-last:], titles[-last:], h.spec, out,
                            suptitle=f"memorial map of {cls!r} in {home!r}, λ = {lam:g} ({decay} decay)")
