"""Early stop waits while the objects seen this task stand away from where the memory put their classes."""

from __future__ import annotations

import numpy as np

from services.mapping.semantic import ObjectTrack
from services.planner.episode import EpisodeRunner
from services.planner.evidence import Observation
from services.planner.settings import PlannerCoreSettings
from world.grid import GridSpec
from world.vocabulary import class_id

SPEC = GridSpec(0.0, 0.0, 0.25, 8, 8)
C = 1 + max(class_id(n) for n in ("apple", "mug", "bowl", "fridge"))


def memory_with(places: dict[str, tuple[int, int]]) -> np.ndarray:
    """A memorial map that puts each class at one cell (row, col)."""
    m = np.zeros((*SPEC.shape, C), dtype=np.float32)
    for name, (r, c) in places.items():
        m[r, c, class_id(name)] = 1.0
    return m


def seen(*objects: tuple[str, float, float]) -> Observation:
    """This task's evidence: confirmed tracks of objects at map (x, y)."""
    tracks = tuple(ObjectTrack(class_id(n), np.array([x, y, 0.9]), np.full(3, 0.08), observations=5, weight=50.0)
                   for n, x, y in objects)
    return Observation(SPEC, np.zeros(SPEC.shape, bool), np.zeros((*SPEC.shape, C), np.float32), tracks)


class _Quadrants:
    """A layout stand-in: four receptacles, one per quadrant of the 8 x 8 grid."""

    viewpoints = {"q00": None, "q01": None, "q10": None, "q11": None}

    def region_holders(self, region: np.ndarray, names: list[str], spec: GridSpec, margin: float
                       ) -> dict[str, np.ndarray]:
        out = {}
        for name in names:
            cells = np.zeros(spec.shape, bool)
            r, c = int(name[1]), int(name[2])
            cells[4 * r:4 * r + 4, 4 * c:4 * c + 4] = True
            if (cells & region).any():
                out[name] = cells & region
        return out


def trust(memory: np.ndarray | None, obs: Observation, **kw: float) -> str:
    runner = EpisodeRunner(_Quadrants(), None, PlannerCoreSettings(**kw))  # type: ignore[arg-type]
    return runner._memory_trust(memory, obs)


def trusted(memory: np.ndarray | None, obs: Observation, **kw: float) -> bool:
    return trust(memory, obs, **kw) == "trusted"


def test_objects_where_memory_put_them_keep_early_stop_allowed() -> None:
    memory = memory_with({"apple": (1, 1), "mug": (5, 5), "bowl": (2, 6)})
    # cell (row 1, col 1) is x, y in [0.25, 0.5)
    assert trusted(memory, seen(("apple", 0.3, 0.3), ("mug", 1.4, 1.4), ("bowl", 0.1, 1.9)))


def test_objects_away_from_their_memory_hold_early_stop_back() -> None:
    memory = memory_with({"apple": (1, 1), "mug": (5, 5), "bowl": (2, 6)})
    moved = seen(("apple", 1.9, 0.1), ("mug", 0.1, 0.1), ("bowl", 1.4, 1.4))
    assert trust(memory, moved) == "distrusted"
    assert trusted(memory, moved, trust_share=0.0)  # the thesis's rule


def test_agreement_no_better_than_chance_holds_early_stop_back() -> None:
    # apples have been found in three of the four receptacles: an arrangement that ignores the habits agrees
    # with the memory for 3 in 4 apples by chance
    memory = memory_with({"apple": (1, 1)})
    memory[1, 5, class_id("apple")] = memory[5, 1, class_id("apple")] = 1.0
    two_of_three = seen(("apple", 0.3, 0.3), ("apple", 1.4, 0.3), ("apple", 1.9, 1.9))
    assert trust(memory, two_of_three) == "distrusted"
    assert trusted(memory, two_of_three, trust_beyond_chance=0.0)  # the share alone (2/3 >= 0.6) trusts it
    assert trusted(memory, seen(("apple", 0.3, 0.3), ("apple", 1.4, 0.3), ("apple", 0.3, 1.4)))


def test_early_stop_waits_for_enough_judged_objects() -> None:
    memory = memory_with({"apple": (1, 1)})
    assert trust(memory, seen()) == "unknown"  # nothing looked at yet: a region seen from the dock is no evidence
    # one judged object, where memory put it (the mug's class has no region): below trust_min_objects
    assert trust(memory, seen(("apple", 0.3, 0.3), ("mug", 0.1, 0.1))) == "unknown"
    assert trusted(memory, seen(("apple", 0.3, 0.3), ("apple", 0.4, 0.4)))
    assert not trusted(memory, seen(("apple", 1.9, 0.1), ("apple", 1.9, 1.9)))
    assert trusted(None, seen(("apple", 1.9, 0.1), ("apple", 1.9, 1.9)))  # no memory: nothing to distrust


def test_receptacles_do_not_count_as_evidence() -> None:
    memory = memory_with({"apple": (1, 1), "fridge": (6, 6)})
    # the fridge never moves: counted, it would make 2 of 3 agree; only the apples (1 of 2) are judged
    assert not trusted(memory, seen(("apple", 0.3, 0.3), ("apple", 0.1, 1.9), ("fridge", 1.6, 1.6)))


def test_early_stop_needs_a_memory_of_enough_tasks() -> None:
    from services.planner.evidence import Recollection
    from services.planner.question import parse_question

    q = parse_question("Is there an apple in the room?")
    memory = memory_with({"apple": (2, 3)})
    runner = EpisodeRunner(None, None, PlannerCoreSettings(early_stop_min_tasks=4))  # type: ignore[arg-type]
    assert runner._critical_region(q, Recollection(memory, 3), []) is None
    region = runner._critical_region(q, Recollection(memory, 4), [])
    assert region is not None and region[2, 3] and region.sum() == 1
    assert runner._critical_region(q, None, []) is None


class _TwoReceptacles:
    """A layout stand-in: a fridge on cells (1, 1..2) and a table on (5, 5)."""

    viewpoints = {"fridge": None, "table_top": None}

    def receptacle_cells(self, name: str, spec: GridSpec) -> np.ndarray:
        cells = np.zeros(spec.shape, bool)
        if name == "fridge":
            cells[1, 1:3] = True
        else:
            cells[5, 5] = True
        return cells


def test_a_receptacle_counts_as_observed_only_once_looked_into() -> None:
    obs = Observation(SPEC, np.ones(SPEC.shape, bool), np.zeros((*SPEC.shape, C), np.float32), ())
    runner = EpisodeRunner(_TwoReceptacles(), None, PlannerCoreSettings())  # type: ignore[arg-type]
    seen = runner._region_view(obs, set())
    assert not seen[1, 1:3].any() and not seen[5, 5] and seen[0, 0]  # the floor counts as seen
    seen = runner._region_view(obs, {"fridge"})
    assert seen[1, 1:3].all() and not seen[5, 5]
    thesis = EpisodeRunner(_TwoReceptacles(), None, PlannerCoreSettings(region_seen_from_afar=True))  # type: ignore[arg-type]
    assert thesis._region_view(obs, set()).all()


def test_counting_searches_run_to_the_end_unless_asked() -> None:
    from services.planner.evidence import Recollection
    from services.planner.question import Question

    recalled = Recollection(memory_with({"apple": (1, 1)}), tasks=8)

    def region(q: Question, **kw: float) -> np.ndarray | None:
        runner = EpisodeRunner(None, None, PlannerCoreSettings(decay_lambda=0.5, **kw))  # type: ignore[arg-type]
        return runner._critical_region(q, recalled, [])

    assert region(Question("counting", "apple"), early_stop_counting=False) is None  # a count needs every instance
    counted = region(Question("counting", "apple"), early_stop_counting=True)
    assert counted is not None and counted[1, 1]
    found = region(Question("existence", "apple"))
    assert found is not None and found[1, 1] and found.sum() == 1


def test_a_count_stops_early_only_once_all_of_the_region_is_seen() -> None:
    from services.planner.question import Question

    runner = EpisodeRunner(None, None, PlannerCoreSettings(early_stop_counting=True))  # type: ignore[arg-type]
    assert runner._stop_share(Question("counting", "apple")) == 1.0
    assert runner._stop_share(Question("existence", "apple")) == runner.settings.theta == 0.95
    looser = EpisodeRunner(None, None, PlannerCoreSettings(count_theta=0.9))  # type: ignore[arg-type]
    assert looser._stop_share(Question("counting", "apple")) == 0.9
