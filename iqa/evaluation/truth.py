"""The true answer of a question in an arrangement (evaluation only: the robot never sees this)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from services.planner.question import Question
from world.arrangement import MAX_COUNT, Arrangement
from world.scene import Scene
from world.vocabulary import CLASS_NAMES, class_id


def true_answer(question: Question, arrangement: Arrangement) -> str:
    """"yes"/"no" for existence and containment, the instance count for counting."""
    objs = [o for o in arrangement.objects if o.cls == question.object]
    if question.type == "existence":
        return "yes" if objs else "no"
    if question.type == "counting":
        return str(len(objs))
    return "yes" if any(o.receptacle_kind == question.container for o in objs) else "no"


def habit_presence(scene: Scene, habits: Mapping[str, Mapping[str, float]]) -> np.ndarray:
    """(R, C) over the scene's receptacles: the chance that a receptacle holds at least one instance of a class
    in an arrangement drawn from `habits` (0..MAX_COUNT instances, uniform, each placed by habit; a full
    receptacle's redraws are not modelled). What a memory could at best know of a home."""
    rows = {r.name: i for i, r in enumerate(scene.receptacles)}
    out = np.zeros((len(rows), len(CLASS_NAMES)))
    for cls, dist in habits.items():
        total = sum(dist.values())
        for name, weight in dist.items():
            share = weight / total if total > 0 else 0.0
            out[rows[name], class_id(cls)] = np.mean([1.0 - (1.0 - share) ** n for n in range(MAX_COUNT + 1)])
    return out
