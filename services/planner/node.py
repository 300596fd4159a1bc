"""The planner node: the question service. One episode at a time; later questions wait their turn."""

from __future__ import annotations

import logging
import threading
import uuid
from typing import Any

from bus.node import publish_state
from bus.session import Bus
from schemas import registry
from schemas.registry import ServiceName
from schemas.types import new
from services.planner.bus_executor import BusExecutor
from services.planner.episode import EpisodeRunner
from services.planner.layout import HomeLayout
from services.planner.question import QuestionError, parse_question
from services.planner.settings import PlannerSettings
from world.scene import load_scene

log = logging.getLogger(__name__)


def ask_response(**fields: Any) -> Any:
    """An AskQuestion response with defaults for what is not given."""
    base = dict(success=False, message="", type="", object="", container="", answer="", steps=0, path_length=0.0,
                sim_time=0.0, early_stop=False, visited=[])
    base.update(fields)
    return new(f"{registry.ASK_QUESTION}_Response", **base)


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
        try:
            result = self.runner.run(question, req.question, task_id)
            self.executor.finish({"task_id": task_id, "question": req.question, "answer": result.answer})
        finally:
            publish_state(self.bus, "ready", "waiting for a question")
        return ask_response(success=True, message="answered", type=result.type, object=result.object,
                            container=result.container or "", answer=result.answer, steps=result.steps,
                            path_length=result.path_length, sim_time=result.sim_time, early_stop=result.early_stop,
                            visited=result.visited)


def setup(settings: PlannerSettings):
    """The node setup for `bus.node.run_node`."""

    def run(bus: Bus, stop: threading.Event) -> None:
        PlannerNode(bus, settings)
        publish_state(bus, "ready", "waiting for a question")

    return run
