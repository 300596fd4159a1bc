"""Replaying one bench task: the configuration and the memory it started from, rebuilt from the run's memorial
store (`iqa.evaluation.memories`), and the task run again on the fast path with the planner's log, to see why
it was answered as it was."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

from iqa.evaluation.dataset import Dataset, home_scene
from iqa.evaluation.memories import MEMORY_DIR, slug
from iqa.evaluation.records import Config, Episode
from iqa.evaluation.runner import config_stack, home_evidence, run_task
from services.mapping.memory import MemorialMap
from services.mapping.store import MemoryStore


def config_from(settings: dict) -> Config:
    """A configuration from its stored fields (lists back to tuples of pairs)."""
    known = {f.name for f in fields(Config)}
    values = {k: v for k, v in settings.items() if k in known}
    for key in ("policy", "semantic", "detector"):
        values[key] = tuple(tuple(pair) for pair in values.get(key, ()))
    return Config(**values)


def stores(run: Path, split: str) -> list[Path]:
    """A run's memorial stores of one split."""
    return sorted((run / MEMORY_DIR).glob(f"{split}--*.sqlite"))


def find_store(run: Path, split: str, config: str | None) -> Path:
    """The store of a split and configuration (by name or file slug; default: the split's only or first store);
    ValueError listing the stores there are."""
    found = stores(run, split)
    if not found:
        raise ValueError(f"no memorial store of the {split} split under {run / MEMORY_DIR}")
    if config is None:
        return found[0]
    wanted = [p for p in found if p.stem.partition("--")[2] in (slug(config), config)]
    if not wanted:
        raise ValueError(f"no store for configuration {config!r}; there are: "
                         f"{', '.join(p.stem.partition('--')[2] for p in found)}")
    return wanted[0]


def memory_before(store_path: Path, home: str, index: int) -> tuple[Config, MemorialMap, list[dict]]:
    """The configuration of a store, the memory the home's task `index` started from (the earlier tasks
    folded in) and what each earlier task found where (its place evidence); ValueError if the store has no such
    task."""
    with MemoryStore(store_path) as store:
        if home not in store.homes():
            raise ValueError(f"{store_path.name} has no home {home!r}; it has {', '.join(store.homes())}")
        records = store.tasks(home)
        target = next((r for r in records if r.meta.get("index") == index), None)
        if target is None:
            raise ValueError(f"{store_path.name} has no task {index} of {home} "
                             f"(tasks {[r.meta.get('index') for r in records]})")
        cfg = config_from(target.meta["settings"])
        memory = MemorialMap.empty(store.home(home).map_shape, cfg.decay_lambda, cfg.decay_mode)
        found = [r.meta.get("found", {}) for r in records if r.seq < target.seq]
        for r in records:
            if r.seq < target.seq:
                memory.add(r.probs, r.coverage)
    return cfg, memory, found


def replay(ds: Dataset, run: Path, split: str, home: str, index: int, config: str | None = None) -> Episode:
    """Run a bench task again from the memory it started with."""
    from services.planner.layout import HomeLayout

    cfg, memory, found = memory_before(find_store(run, split, config), home, index)
    task = next((t for t in ds.splits[split] if t.home == home and t.index == index), None)
    if task is None:
        raise ValueError(f"the dataset has no {split} task {index} of {home}")
    scene = home_scene(ds.home(home))
    stack = config_stack(scene, HomeLayout(scene), cfg, memory, home_evidence(scene, cfg, found))
    return run_task(ds, split, task, cfg, stack)[0]
