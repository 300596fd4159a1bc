"""A bench run's memories: task maps kept in one memorial store per split and configuration, and pictures."""

from __future__ import annotations

import numpy as np
import pytest

from iqa.evaluation import memories
from iqa.evaluation.memories import TaskMap, record, slug, store_path
from services.mapping.memory import MemorialMap
from services.mapping.store import MemoryStore
from world.grid import GridSpec
from world.vocabulary import class_id

SPEC = GridSpec.covering(0.0, 0.0, 2.0, 1.5, 0.25)
CONFIG = "λ=0.25 ES=on thesis"


def task_map(home: str, index: int, obj: str, cell: tuple[int, int], split: str = "reordered") -> TaskMap:
    probs = np.zeros((*SPEC.shape, 21), dtype=np.float32)
    probs[cell[0], cell[1], class_id(obj)] = 1.0
    return TaskMap(CONFIG, split, home, index, f"Is there a {obj} in the room?", obj, probs,
                   np.ones(SPEC.shape, dtype=bool), SPEC, visited=["fridge", f"cabinet_{index}"])


def test_slugs_are_file_names() -> None:
    assert slug("λ=0.25 ES=on thesis learned min_detection_rate=0.6") == \
        "lambda0.25-ESon-thesis-learned-min-detection-rate0.6"


def test_task_maps_land_in_order_and_rebuild_the_memory(tmp_path) -> None:
    maps = [task_map("home_b", 1, "apple", (1, 1)), task_map("home_a", 0, "apple", (2, 3)),
            task_map("home_a", 1, "mug", (0, 0)), task_map("home_a", 0, "mug", (1, 1), split="static")]
    record(tmp_path, maps[:2])
    record(tmp_path, maps[2:])  # a later job's maps go to the same stores
    with MemoryStore(store_path(tmp_path, "reordered", CONFIG)) as store:
        assert store.homes() == ["home_a", "home_b"]
        tasks = store.tasks("home_a")
        assert [t.meta["index"] for t in tasks] == [0, 1] and tasks[1].meta["object"] == "mug"
        assert tasks[1].meta["visited"] == ["fridge", "cabinet_1"]  # where the episode looked, in order
        memory = MemorialMap.empty((*SPEC.shape, 21), 0.25)
        for t in tasks:
            memory.add(t.probs, t.coverage)
        # eq. 3.2: task 0 weighs (1 - λ) against task 1's 1
        assert memory.value()[2, 3, class_id("apple")] == pytest.approx(0.75 / 1.75)
    with MemoryStore(store_path(tmp_path, "static", CONFIG)) as store:
        assert store.count("home_a") == 1
    memories.clear(tmp_path)
    assert not list((tmp_path / "memory").glob("*.sqlite"))


def test_pictures_show_the_first_home_s_most_asked_class(tmp_path) -> None:
    record(tmp_path, [task_map("home_a", i, obj, (1, i)) for i, obj in enumerate(["mug", "apple", "apple"])])
    written = memories.pictures(tmp_path, {CONFIG: (0.25, "uniform"), "λ=0.5 ES=off thesis": (0.5, "uniform")})
    assert [p.name for p in written] == ["memorial_reordered_lambda0.25-ESon-thesis_home_a_apple.png"]
    assert written[0].read_bytes()[:4] == b"\x89PNG"


def test_a_replay_starts_from_the_memory_and_configuration_of_its_task(tmp_path) -> None:
    from dataclasses import asdict, replace

    from iqa.evaluation.records import Config
    from iqa.evaluation.replay import find_store, memory_before

    cfg = replace(Config(0.25, True, camera="160x120"), policy=(("theta", "0.9"),))
    maps = [replace(task_map("home_a", i, "apple", (1, i)), settings=asdict(cfg),
                    found={"table_top": [class_id("apple")]} if i == 1 else {}) for i in range(3)]
    record(tmp_path, maps)
    path = find_store(tmp_path, "reordered", CONFIG)
    assert path == find_store(tmp_path, "reordered", None) == find_store(tmp_path, "reordered", slug(CONFIG))
    again, memory, found = memory_before(path, "home_a", 2)
    assert again == cfg and memory.n == 2  # tasks 0 and 1 folded in, not task 2
    assert found == [{}, {"table_top": [class_id("apple")]}]  # what each looked at and found, for the evidence
    assert memory.value()[1, 1, class_id("apple")] > 0 and memory.value()[1, 2, class_id("apple")] == 0
    with pytest.raises(ValueError, match="no task 7 of home_a"):
        memory_before(path, "home_a", 7)
    with pytest.raises(ValueError, match="no home 'home_z'"):
        memory_before(path, "home_z", 0)
    with pytest.raises(ValueError, match="no store for configuration 'λ=0.5 ES=on thesis'; there are: "):
        find_store(tmp_path, "reordered", "λ=0.5 ES=on thesis")
    with pytest.raises(ValueError, match="no memorial store of the static split"):
        find_store(tmp_path, "static", None)


def test_the_picture_shows_a_class_the_memory_holds(tmp_path) -> None:
    from dataclasses import replace

    unseen = [replace(task_map("home_a", i, "apple", (1, i)), object="fork") for i in range(2)]  # forks asked, not seen
    record(tmp_path, [*unseen, task_map("home_a", 2, "apple", (2, 2))])
    written = memories.pictures(tmp_path, {CONFIG: (0.25, "uniform")})
    assert [p.name for p in written] == ["memorial_reordered_lambda0.25-ESon-thesis_home_a_apple.png"]
