"""Resuming a stopped `iqa bench` run: its plan, and which of its (split, home, configuration) jobs finished.

A run's folder keeps `plan.json` (the dataset, configurations, splits, homes and a hash of the code and
detector weights; no environment variable changes a bench run, DESIGN §7) beside the episodes it wrote as
jobs finished, on whatever pool (worker processes or a Ray cluster) ran them. A run resumed in the same folder
must have the same plan; a job counts as finished when its configuration answered every task of its home and,
for a memory configuration, its store holds all those tasks' maps. A job stopped part-way runs again from its
first task (memory is sequential), its maps removed from the store first.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import asdict
from functools import cache
from pathlib import Path
from typing import Any

from iqa.evaluation.dataset import Dataset, dataset_id
from iqa.evaluation.jobs import JobKey, remembers
from iqa.evaluation.memories import store_path
from iqa.evaluation.records import EPISODES_FILE, Config, Episode
from world.versioned import source_digest

PLAN = "plan.json"
_ROOT = Path(__file__).resolve().parents[2]
CODE_GLOBS = ("schemas/**/*.py", "world/**/*.py", "bus/**/*.py", "services/**/*.py", "iqa/**/*.py",
              "services/perception/weights/*.pt")


class ResumeError(ValueError):
    """A run that cannot be resumed: no plan, or another plan."""


@cache
def code_version() -> str:
    """A short hash of the code and shipped weights an episode depends on."""
    files = {p.relative_to(_ROOT).as_posix() for g in CODE_GLOBS for p in _ROOT.glob(g) if "__pycache__" not in p.parts}
    return source_digest(_ROOT, files)


def weights_versions(configs: Iterable[Config]) -> dict[str, str]:
    """A short hash of each detector weights file the configurations name (`--detector weights=FILE`)."""
    named = {dict(c.detector)["weights"] for c in configs if "weights" in dict(c.detector)}
    return {w: source_digest(Path(w).resolve().parent, [Path(w).name]) for w in sorted(named)}


def plan_of(ds: Dataset, configs: Iterable[Config], splits: Iterable[str], homes: Iterable[str]) -> dict[str, Any]:
    """What a run is made of (as JSON reads it back); two runs with equal plans give the same episodes."""
    configs = list(configs)
    plan = {"dataset": dataset_id(ds), "configs": [asdict(c) for c in configs], "splits": list(splits),
            "homes": list(homes), "code": code_version(), "weights": weights_versions(configs)}
    return json.loads(json.dumps(plan, ensure_ascii=False))


def save_plan(out: Path, plan: dict[str, Any], parts: list[dict[str, float]]) -> None:
    """The plan, with the (episodes, seconds) of each part of the run so far."""
    out.mkdir(parents=True, exist_ok=True)
    (out / PLAN).write_text(json.dumps({**plan, "parts": parts}, indent=1, ensure_ascii=False))


def load_plan(out: Path, plan: dict[str, Any]) -> list[dict[str, float]]:
    """The parts of the earlier run in `out`; ResumeError if there is none or its plan differs."""
    path = out / PLAN
    try:
        stored = json.loads(path.read_text())
    except FileNotFoundError:
        raise ResumeError(f"{path}: no run to resume (start it without --resume)") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise ResumeError(f"{path}: unreadable ({exc}); start afresh without --resume") from None
    if not isinstance(stored, dict):
        raise ResumeError(f"{path}: not a bench plan; start afresh without --resume")
    environment = stored.get("environment")  # a plan written before bench runs stopped reading IQA_* variables
    if environment:
        raise ResumeError(f"{path}: the earlier run took settings from the environment ({', '.join(environment)}), "
                          "which a bench run no longer reads (each is an option now); start afresh without --resume")
    differ = [k for k in plan if stored.get(k) != plan[k]]
    if differ:
        raise ResumeError(f"{path}: the earlier run had another {', '.join(differ)}; resume it with the same "
                          "options and code, or start afresh without --resume")
    parts = stored.get("parts", [])
    return parts if isinstance(parts, list) else []


def load_episodes(out: Path) -> list[Episode]:
    """The episodes an earlier run wrote (none if it wrote none); ResumeError if the file is malformed."""
    path = out / EPISODES_FILE
    if not path.exists():
        return []
    try:
        return [Episode(**e) for e in json.loads(path.read_text())]
    except (OSError, json.JSONDecodeError, TypeError) as exc:
        raise ResumeError(f"{path}: not a bench run's episodes ({exc}); start afresh without --resume") from None


def finished_jobs(out: Path, ds: Dataset, configs: list[Config], splits: Iterable[str], homes: Iterable[str],
                  episodes: list[Episode]) -> set[JobKey]:
    """The jobs whose episodes (and memory maps) are all there: a memory configuration's sequence of a home
    when every task is answered and its store holds all their maps; a memoryless configuration's single tasks
    that are answered."""
    answered = {(e.split, e.home, e.config, e.index) for e in episodes}
    done: set[JobKey] = set()
    for split in splits:
        for home in homes:
            tasks = [t.index for t in ds.splits[split] if t.home == home]
            for c in configs:
                if not remembers(c):
                    done |= {(split, home, c.name, i) for i in tasks if (split, home, c.name, i) in answered}
                elif (all((split, home, c.name, i) in answered for i in tasks)
                      and _stored(store_path(out, split, c.name), home) == len(tasks)):
                    done.add((split, home, c.name, None))
    return done


def forget_unfinished(out: Path, jobs: Iterable[JobKey]) -> None:
    """Remove the maps of the memory sequences that run again from their stores."""
    from services.mapping.store import MemoryStore

    for split, home, config, task in jobs:
        path = store_path(out, split, config)
        if task is None and path.exists():
            with MemoryStore(path) as store:
                if home in store.homes():
                    store.remove_home(home)


def _stored(path: Path, home: str) -> int:
    """How many task maps of the home a store holds (0 if there is no store)."""
    from services.mapping.store import MemoryStore

    if not path.exists():
        return 0
    with MemoryStore(path) as store:
        return store.count(home) if home in store.homes() else 0
