"""Fit the place prior on the training homes' tasks (never the test homes'): per class, the share of the
receptacles of each kind, and of all receptacles, that hold at least one instance in a task."""

from __future__ import annotations

from collections import defaultdict

from iqa.evaluation.dataset import Dataset, dataset_id, home_scene, task_arrangement
from services.planner.place_prior import PlacePrior
from world.vocabulary import OBJECT_CLASSES


def fit_place_prior(ds: Dataset) -> PlacePrior:
    """The prior of the dataset's training split."""
    tasks = ds.splits["train"]
    if not tasks:
        raise ValueError("the dataset has no training tasks to fit a place prior on")
    scenes = {h: home_scene(ds.home(h)) for h in sorted({t.home for t in tasks})}
    held: dict[tuple[str, str], int] = defaultdict(int)
    per_kind: dict[str, int] = defaultdict(int)
    for task in tasks:
        scene = scenes[task.home]
        for r in scene.receptacles:
            per_kind[r.kind] += 1
        for cls, rec in {(o.cls, o.receptacle) for o in task_arrangement(ds, "train", task, scene).objects}:
            held[(cls, scene.receptacle(rec).kind)] += 1
    total = sum(per_kind.values())
    kinds = {c: {k: round(held[(c, k)] / n, 5) for k, n in sorted(per_kind.items())} for c in OBJECT_CLASSES}
    anywhere = {c: round(sum(held[(c, k)] for k in per_kind) / total, 5) for c in OBJECT_CLASSES}
    return PlacePrior(kinds=kinds, anywhere=anywhere,
                      source={"dataset": dataset_id(ds), "split": "train", "homes": len(scenes), "tasks": len(tasks)})
