"""Question answering on the fast path (the service cores in one process) in a fixed arrangement."""

from __future__ import annotations

import pytest

from iqa.evaluation.localstack import LocalStack
from services.mapping.memory import MemorialMap
from services.perception.detector import OracleDetector
from services.planner.episode import EpisodeRunner
from services.planner.question import parse_question
from services.planner.settings import PlannerCoreSettings
from support.episodes import fixed_arrangement
from world.scene import DEFAULT_SCENE, load_scene

pytestmark = pytest.mark.slow  # whole episodes in DART
SCENE = load_scene(DEFAULT_SCENE)


@pytest.fixture(scope="module")
def stack() -> LocalStack:
    """One in-process stack for the module (its layout caches the door approach poses)."""
    return LocalStack(SCENE, detector=OracleDetector())  # the planner's logic, not perception, is under test


def ask(stack: LocalStack, text: str, settings: PlannerCoreSettings | None = None):
    """Run one episode in the fixed arrangement."""
    stack.load(fixed_arrangement(SCENE))
    runner = EpisodeRunner(stack.layout, stack, settings or PlannerCoreSettings(use_memory=False))
    return runner.run(parse_question(text), text, "test")


PLAIN: dict[str, object] = {}


def ask_plainly(stack: LocalStack, text: str):
    """The memoryless episode of a question, run once per module (the same arrangement gives the same episode)."""
    if text not in PLAIN:
        PLAIN[text] = ask(stack, text)
    return PLAIN[text]


@pytest.mark.parametrize(("question", "answer"), [
    ("Is there an apple in the room?", "yes"),
    ("Is there a tomato in the room?", "no"),
    ("How many spoons are there in the room?", "2"),
    ("Is there a mug in the microwave?", "yes"),
    ("Is there a bowl in the microwave?", "no"),
])
def test_questions_in_a_fixed_arrangement(stack, question: str, answer: str) -> None:
    result = ask(stack, question)
    PLAIN.setdefault(question, result)
    assert result.answer == answer, result.primitives
    assert 0 < result.steps <= 1000 and result.sim_time > 0
    if result.type == "contains":  # the arm opened the door in DART
        assert "open(microwave)" in result.primitives and stack.sim.sim.door_angles()["microwave"] > 0.5


def test_memory_shortens_the_second_task_and_early_stop_fires(stack) -> None:
    memory = MemorialMap.empty(stack.mapping.semantic.probs.shape, 0.5)
    stack.use_memory(memory)
    settings = PlannerCoreSettings(use_memory=True, decay_lambda=0.5, early_stop_min_tasks=1, early_stop_counting=True)
    first = ask(stack, "How many spoons are there in the room?", settings)
    stack.finish()
    second = ask(stack, "How many spoons are there in the room?", settings)
    stack.use_memory(None)
    assert first.answer == second.answer == "2"
    assert not first.early_stop and second.early_stop
    assert second.steps < first.steps


def test_closer_looks_bring_the_camera_to_surfaces_for_a_small_class_and_cost_steps(stack) -> None:
    closer_settings = PlannerCoreSettings(use_memory=False, look_closer=True)
    plain = ask_plainly(stack, "Is there a spoon in the room?")
    closer = ask(stack, "Is there a spoon in the room?", closer_settings)
    looks = [p for p in closer.primitives if p.startswith("look(")]
    assert looks and not any(p.startswith("look(") for p in plain.primitives)
    assert all(closer.primitives[closer.primitives.index(p) + 1] == "tuck" for p in looks)  # driven tucked again
    assert closer.answer == plain.answer == "yes" and closer.steps > plain.steps  # the price, counted
    apple = ask(stack, "Is there an apple in the room?", closer_settings)
    assert not any(p.startswith("look(") for p in apple.primitives)  # not a class worth it


def test_place_evidence_ends_a_count_once_the_places_left_are_unlikely(stack) -> None:
    stack.use_memory(MemorialMap.empty(stack.mapping.semantic.probs.shape, 0.25))
    settings = PlannerCoreSettings(use_memory=True, decay_lambda=0.25, early_stop_rule="evidence", stop_risk=0.05)
    first = ask(stack, "How many spoons are there in the room?", settings)
    found = stack.found_in(first.looked)
    for _ in range(5):  # the home shown with its spoons at the same places five times
        stack.finish(found)
    evidence = stack.places()
    second = ask(stack, "How many spoons are there in the room?", settings)
    stack.use_memory(None)
    assert evidence is not None and evidence.n == 5 and evidence.found.any()
    assert first.answer == second.answer == "2"
    assert not first.early_stop and second.early_stop  # no evidence yet: the whole room; then the likely places
    assert second.steps < first.steps and set(second.looked) < set(first.looked)
