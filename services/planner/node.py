"""The planner node: the question service. One episode at a time; later questions wait their turn."""

from __future__ import annotations

import logging
import threading
import uuid
from typing import Any

from bus.node import publish_state
from bus.session import Bus, BusError
from schemas import registry
from schemas.registry import ServiceName
from schemas.types import new
from services.planner.bus_executor import BusExecutor, DependencyLost
from services.planner.episode import EpisodeRunner
from services.planner.evidence import objects_in
from services.planner.layout import HomeLayout
from services.planner.question import QuestionError, parse_question
from services.planner.settings import PlannerSettings
from world.scene import load_scene

log = logging.getLogger(__name__)
LOSS_GRACE = 1.0  # s a failed call waits for the token of a process that died under it to go too


def ask_response(**fields: Any) -> Any:
    """An AskQuestion response with defaults for what is not given."""
    base = dict(success=False, message="", type="", object="", container="", answer="", steps=0, path_length=0.0,
                sim_time=0.0, early_stop=False, visited=[])
    base.update(fields)
    return new(f"{registry.ASK_QUESTION}_Response", **base)


class QuestionFailed(RuntimeError):
    """A question that could not be answered because the stack failed under it."""


class PlannerNode:
    """Serves qa/ask: parse, run the episode through the bus, store the task in memory, answer."""

    def __init__(self, bus: Bus, settings: PlannerSettings) -> None:
        self.bus, self.settings = bus, settings
        self.layout = HomeLayout(load_scene(settings.home_file))
        self.executor = BusExecutor(bus, settings, self.layout)
        self.runner = EpisodeRunner(self.layout, self.executor, settings.policy)
        bus.serve(ServiceName.ASK, self._on_ask)

    def _on_ask(self, req: Any) -> Any:
        try:
            question = parse_question(req.question)
        except QuestionError as exc:
            return ask_response(message=str(exc))
        task_id = req.task_id or uuid.uuid4().hex[:8]
        publish_state(self.bus, "busy", f"task {task_id}: {req.question}")
        stored = False
        try:
            result = self.runner.run(question, req.question, task_id)
            stored = None  # unknown until mapping answers: it may die after its commit
            self.executor.finish({"task_id": task_id, "question": req.question, "answer": result.answer,
                                  "found": self._found(result.looked)})
            publish_state(self.bus, "answered", f"task {task_id}: {req.question} -> {result.answer} in "
                          f"{result.steps} steps" + (", early stop" if result.early_stop else ""))
        except BusError as exc:
            raise QuestionFailed(self._failure(exc, task_id, stored)) from None
        finally:
            publish_state(self.bus, "ready", "waiting for a question")
        return ask_response(success=True, message="answered", type=result.type, object=result.object,
                            container=result.container or "", answer=result.answer, steps=result.steps,
                            path_length=result.path_length, sim_time=result.sim_time, early_stop=result.early_stop,
                            visited=result.visited)

    def _found(self, looked: list[str]) -> dict[str, list[int]]:
        """Per receptacle the task looked at, the classes of the confirmed objects standing in it (the place
        evidence a finished task adds)."""
        return objects_in(self.executor.observe(), [self.layout.scene.receptacle(n) for n in looked])

    def _failure(self, exc: BusError, task_id: str, stored: bool | None) -> str:
        """Why a question failed: the call that failed, the processes that went down, what became of the task."""
        why = str(exc)
        if not isinstance(exc, DependencyLost):
            down = self.executor.watch.lost_since(self.executor.mark, wait=LOSS_GRACE)
            if set(down) == self.executor.watch.expected:
                why += " (every other process went away at once: the router went down)"
            elif down:
                why += f" ({', '.join(down)} went down during the question)"
        fate = (f"task {task_id} was not stored" if stored is False else
                f"task {task_id} may have been stored (the call that stores it failed)")
        return f"{why}; {fate}"


def setup(settings: PlannerSettings):
    """The node setup for `bus.node.run_node`."""

    def run(bus: Bus, stop: threading.Event) -> None:
        PlannerNode(bus, settings)
        publish_state(bus, "ready", "waiting for a question")

    return run
