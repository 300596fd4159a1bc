"""The memories a bench run built: every memory configuration's task maps, kept in memorial stores under the
run's folder (one SQLite `MemoryStore` per split and configuration, one home per test home), and pictures of a
class's memorial map over a home's task sequence (like the thesis's Tables 3-1/3-2).

The workers send their task maps back with their episodes; only the main process writes the stores. A store
lets a later diagnosis rebuild the memory any task started from (`MemoryStore.tasks`, then `MemorialMap.add`).
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from services.mapping.store import MemoryStore
from world.grid import GridSpec
from world.scene import Scene

MEMORY_DIR = "memory"


@dataclass
class TaskMap:
    """One finished task's semantic map and coverage, as a memory configuration folded it in."""

    config: str
    split: str
    home: str
    index: int
    question: str
    object: str
    probs: np.ndarray  # float32 (H, W, C)
    coverage: np.ndarray  # bool (H, W)
    spec: GridSpec
    settings: dict = field(default_factory=dict)  # the configuration's fields (`Config`), to replay its tasks
    visited: list[str] = field(default_factory=list)  # the receptacles the episode went to, in order
    found: dict[str, list[int]] = field(default_factory=dict)  # receptacles it looked at -> classes found there


def slug(text: str) -> str:
    """A file-name-safe form of a configuration's name ("λ=0.25 ES=on thesis" -> "lambda0.25-ESon-thesis")."""
    text = text.replace("λ", "lambda")
    return re.sub(r"[^A-Za-z0-9.]+", "-", text.replace("=", "")).strip("-")


def store_path(out: Path, split: str, config: str) -> Path:
    """The memorial store of one split and configuration under a run's folder."""
    return out / MEMORY_DIR / f"{split}--{slug(config)}.sqlite"


def clear(out: Path) -> None:
    """Remove the stores of an earlier run in the same folder (a run's stores hold its own tasks only)."""
    folder = out / MEMORY_DIR
    if folder.is_dir():
        for path in folder.glob("*.sqlite*"):
            path.unlink()


def record(out: Path, maps: list[TaskMap]) -> None:
    """Append the task maps, in task order per (split, configuration, home), to their stores."""
    groups: dict[Path, list[TaskMap]] = {}
    for m in sorted(maps, key=lambda m: (m.split, m.config, m.home, m.index)):
        groups.setdefault(store_path(out, m.split, m.config), []).append(m)
    for path, items in groups.items():
        path.parent.mkdir(parents=True, exist_ok=True)
        with MemoryStore(path) as store:
            for m in items:
                store.add_home(m.home, m.spec, m.probs.shape[2])
                store.add_task(m.home, m.probs, m.coverage, {"index": m.index, "question": m.question,
                                                              "object": m.object, "config": m.config,
                                                              "settings": m.settings, "visited": m.visited,
                                                              "found": m.found})


def most_asked(store: MemoryStore, home: str, lam: float, decay: str) -> str:
    """The object class a home's questions asked about most among those its final memory holds (first asked on
    a tie; the most asked of all if the memory holds none of them)."""
    from services.mapping.memory import MemorialMap
    from world.vocabulary import class_id

    records = store.tasks(home)
    memory = MemorialMap.empty(store.home(home).map_shape, lam, decay)
    for rec in records:
        memory.add(rec.probs, rec.coverage)
    final = memory.value()
    ranked = [cls for cls, _ in Counter(rec.meta["object"] for rec in records).most_common()]
    return next((cls for cls in ranked if final[..., class_id(cls)].max() > 0.0), ranked[0])


def pictures(out: Path, decay_of: dict[str, tuple[float, str]], last: int = 6,
             scene_of: Callable[[str], Scene] | None = None) -> list[Path]:
    """For each store, the memorial map of the first home's most asked class (of those it remembers) after each
    of its last `last` tasks, as `memorial_<split>_<configuration>_<home>_<class>.png` (`decay_of`:
    configuration -> (λ, decay)), over the home's layout when `scene_of` gives its scene."""
    from iqa.memoryviz import memorial_sequence_png

    written = []
    for path in sorted((out / MEMORY_DIR).glob("*.sqlite")):
        split, _, config_slug = path.stem.partition("--")
        config = next((c for c in decay_of if slug(c) == config_slug), None)
        if config is None:
            continue
        lam, decay = decay_of[config]
        with MemoryStore(path) as store:
            homes = store.homes()
            if not homes:
                continue
            home, cls = homes[0], most_asked(store, homes[0], lam, decay)
        png = out / f"memorial_{split}_{config_slug}_{home}_{cls.replace(' ', '-')}.png"
        scene = scene_of(home) if scene_of is not None else None
        written.append(memorial_sequence_png(path, home, cls, lam, png, decay, last, scene))
    return written
