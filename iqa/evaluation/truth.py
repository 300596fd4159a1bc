"""The true answer of a question in an arrangement (evaluation only: the robot never sees this)."""

from __future__ import annotations

from services.planner.question import Question
from world.arrangement import Arrangement


def true_answer(question: Question, arrangement: Arrangement) -> str:
    """"yes"/"no" for existence and containment, the instance count for counting."""
    objs = [o for o in arrangement.objects if o.cls == question.object]
    if question.type == "existence":
        return "yes" if objs else "no"
    if question.type == "counting":
        return str(len(objs))
    return "yes" if any(o.receptacle_kind == question.container for o in objs) else "no"
