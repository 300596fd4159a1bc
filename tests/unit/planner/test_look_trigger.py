"""With look_when=unsure, a closer look follows a scan only where the map is unsure of the asked class."""

from __future__ import annotations

import numpy as np
import pytest

from services.mapping.semantic import ObjectTrack
from services.planner.episode import EpisodeRunner
from services.planner.evidence import Observation
from services.planner.layout import HomeLayout
from services.planner.question import parse_question
from services.planner.settings import PlannerCoreSettings
from world.grid import GridSpec
from world.scene import DEFAULT_SCENE, load_scene
from world.vocabulary import CLASS_NAMES, class_id

SPEC = GridSpec(-1.0, -1.0, 0.05, 120, 120)


@pytest.fixture(scope="module")
def layout() -> HomeLayout:
    return HomeLayout(load_scene(DEFAULT_SCENE))


def observation(layout: HomeLayout, prob: dict[str, float] | None = None, *objects: str) -> Observation:
    """Live evidence after a scan of the table top: class probabilities over it and confirmed tracks there."""
    probs = np.zeros((*SPEC.shape, len(CLASS_NAMES)), np.float32)
    cells = layout.receptacle_cells("table_top", SPEC)
    for name, p in (prob or {}).items():
        probs[..., class_id(name)][cells] = p
    rec = layout.scene.receptacle("table_top")
    top = np.array([rec.center[0], rec.center[1], rec.bottom + 0.03])
    tracks = tuple(ObjectTrack(class_id(n), top, np.full(3, 0.06), observations=5, weight=50.0) for n in objects)
    return Observation(SPEC, cells, probs, tracks)


def unsure(layout: HomeLayout, obs: Observation, question: str = "How many spoons are there in the room?") -> bool:
    runner = EpisodeRunner(layout, None, PlannerCoreSettings(look_closer=True, look_when="unsure"))  # type: ignore
    return runner._unsure_at(parse_question(question), layout.viewpoints["table_top"], obs)


def test_a_bare_surface_gets_no_second_look(layout: HomeLayout) -> None:
    assert not unsure(layout, observation(layout))
    assert not unsure(layout, observation(layout, {"spoon": 0.1}))  # below look_min_prob: a stray score


def test_the_class_seen_there_or_objects_that_may_hide_it_get_a_look(layout: HomeLayout) -> None:
    assert unsure(layout, observation(layout, {"spoon": 0.5}))  # detected once, not confirmed
    assert unsure(layout, observation(layout, None, "bowl"))  # something a spoon may lie behind
    assert not unsure(layout, observation(layout, {"fork": 0.9}), "Is there a knife in the room?")  # another class
    assert unsure(layout, observation(layout, {"knife": 0.3}), "Is there a knife in the room?")
