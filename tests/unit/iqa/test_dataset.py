"""IQUAD-style datasets: balance, determinism, files, ground truth and how arrangements follow habits."""

from __future__ import annotations

import functools
import json
from collections import Counter
from pathlib import Path

import pytest

from iqa.evaluation.dataset import (
    SPLITS,
    TEMPLATES,
    Dataset,
    DatasetError,
    HomeEntry,
    Task,
    dataset_id,
    dataset_json,
    dataset_to_dict,
    generate_dataset,
    home_scene,
    load_dataset,
    question_text,
    save_dataset,
    task_arrangement,
)
from iqa.evaluation.truth import true_answer
from services.planner.question import parse_question
from world.arrangement import instance_counts
from world.scene import Scene
from world.vocabulary import OBJECT_CLASSES, OPENABLE_RECEPTACLES, RECEPTACLE_CLASSES

SMALL = {"train_homes": 3, "test_homes": 2, "tasks_per_home": 12}


@functools.cache
def small(seed: int = 0, firmness: float = 1.0) -> Dataset:
    """A small dataset (cached across tests)."""
    return generate_dataset(seed=seed, firmness=firmness, **SMALL)


@functools.cache
def _kitchen(entry: HomeEntry) -> Scene:
    return home_scene(entry)


def scene_of(ds: Dataset, home: str) -> Scene:
    """The kitchen of a dataset's home (cached across tests)."""
    return _kitchen(ds.home(home))


def by_home(tasks: tuple[Task, ...]) -> dict[str, list[Task]]:
    """Tasks grouped by home, in order."""
    out: dict[str, list[Task]] = {}
    for t in tasks:
        out.setdefault(t.home, []).append(t)
    return out


def assert_balanced(tasks: list[Task]) -> None:
    """Types in thirds, yes/no halves per yes/no type and counts 0..3 uniform, each within one task."""
    types = Counter(t.type for t in tasks)
    assert set(types) == {"existence", "counting", "contains"}
    assert max(types.values()) - min(types.values()) <= 1
    for qtype in ("existence", "contains"):
        answers = Counter(t.answer for t in tasks if t.type == qtype)
        assert abs(answers["yes"] - answers["no"]) <= 1, (qtype, answers)
    counts = Counter(t.answer for t in tasks if t.type == "counting")
    values = [counts[str(n)] for n in range(4)]
    assert max(values) - min(values) <= 1, counts


def dominant_share(ds: Dataset, split: str) -> float:
    """Share of all placed objects lying in their class's most habitual receptacle of the home."""
    hits = total = 0
    for t in ds.splits[split]:
        scene = scene_of(ds, t.home)
        for o in task_arrangement(ds, split, t, scene).objects:
            habit = scene.habits[o.cls]
            hits += o.receptacle == max(habit, key=habit.get)
            total += 1
    return hits / total


def off_habit_share(ds: Dataset, split: str) -> float:
    """Share of placed objects lying in a receptacle the home's habits never use for their class."""
    off = total = 0
    for t in ds.splits[split]:
        scene = scene_of(ds, t.home)
        for o in task_arrangement(ds, split, t, scene).objects:
            off += scene.habits[o.cls].get(o.receptacle, 0.0) == 0.0
            total += 1
    return off / total


# -------------------------------------------------------------------------------------- structure


def test_homes_and_splits() -> None:
    ds = small()
    train = [h for h in ds.homes if h.split == "train"]
    test = [h for h in ds.homes if h.split == "test"]
    assert [h.name for h in ds.homes] == [f"home_{i:03d}" for i in range(5)]
    assert len(train) == 3 and len(test) == 2
    assert not {h.seed for h in train} & {h.seed for h in test}
    assert set(ds.splits) == set(SPLITS)
    assert {t.home for t in ds.splits["train"]} == {h.name for h in train}
    for split in ("reordered", "static"):
        assert list(by_home(ds.splits[split])) == [h.name for h in test]


def test_sequences_are_contiguous_and_ordered() -> None:
    ds = small()
    for split, tasks in ds.splits.items():
        groups = by_home(tasks)
        assert sum(len(g) for g in groups.values()) == len(tasks)
        for g in groups.values():
            assert [t.index for t in g] == list(range(SMALL["tasks_per_home"])), split
        homes = [t.home for t in tasks]
        assert homes == sorted(homes)


def test_static_asks_the_reordered_questions() -> None:
    ds = small()
    key = [(t.home, t.index, t.question, t.answer) for t in ds.splits["reordered"]]
    assert key == [(t.home, t.index, t.question, t.answer) for t in ds.splits["static"]]
    seeds = {t.arrangement_seed for t in ds.splits["reordered"]}
    assert not seeds & {t.arrangement_seed for t in ds.splits["static"]}


# -------------------------------------------------------------------------------------- balance


@pytest.mark.parametrize("split", SPLITS)
def test_balance_per_home(split: str) -> None:
    for tasks in by_home(small().splits[split]).values():
        assert_balanced(tasks)


def test_objects_cycle_and_openable_containers_favoured() -> None:
    ds = small()
    for tasks in by_home(ds.splits["train"]).values():
        firsts = [t.object for t in tasks if t.complementary_of is None or t.complementary_of > t.index]
        assert len(set(firsts)) == len(firsts)  # fewer than 13 questions per home: no class repeats
    contains = [t for ts in ds.splits.values() for t in ts if t.type == "contains"]
    openable = sum(t.container in OPENABLE_RECEPTACLES for t in contains)
    assert openable >= 0.5 * len(contains)


def test_complementary_pairs() -> None:
    ds = small()
    pairs = 0
    for tasks in by_home(ds.splits["train"] + ds.splits["reordered"]).values():
        for t in tasks:
            if t.complementary_of is None:
                continue
            other = tasks[t.complementary_of]
            assert other.complementary_of == t.index
            assert (other.question, other.type, other.object, other.container) == (
                t.question, t.type, t.object, t.container)
            assert other.answer != t.answer
            pairs += 1
    assert pairs > 0


def test_templates_parse_back() -> None:
    for qtype, templates in TEMPLATES.items():
        for k in range(len(templates)):
            for cls in OBJECT_CLASSES:
                for container in (RECEPTACLE_CLASSES if qtype == "contains" else (None,)):
                    q = parse_question(question_text(qtype, cls, container, k))
                    assert (q.type, q.object, q.container) == (qtype, cls, container)


def test_default_homes() -> None:
    ds = generate_dataset(tasks_per_home=3)
    assert sum(h.split == "train" for h in ds.homes) == 25
    assert sum(h.split == "test" for h in ds.homes) == 5
    assert len({h.seed for h in ds.homes}) == 30
    assert len(ds.splits["train"]) == 25 * 3
    assert len(ds.splits["reordered"]) == len(ds.splits["static"]) == 5 * 3
    assert [h.seed for h in ds.homes] == [h.seed for h in small().homes[:3]] + [h.seed for h in ds.homes[3:]]


# -------------------------------------------------------------------------------------- determinism and files


def test_same_seed_same_dataset() -> None:
    a, b = small(), generate_dataset(seed=0, **SMALL)
    assert dataset_json(a) == dataset_json(b)
    assert dataset_id(a) == dataset_id(b)
    assert len(dataset_id(a)) == 12


def test_different_seed_different_dataset() -> None:
    a, b = small(0), small(1)
    assert dataset_id(a) != dataset_id(b)
    assert {h.seed for h in a.homes} != {h.seed for h in b.homes}


def test_firmness_changes_only_habit_splits() -> None:
    firm, loose = small(0, 1.0), small(0, 0.0)
    assert dataset_id(firm) != dataset_id(loose)
    assert firm.splits["static"] == loose.splits["static"]


def test_save_load_round_trip(tmp_path: Path) -> None:
    ds = small()
    path = tmp_path / "ds.json"
    save_dataset(ds, path)
    data = json.loads(path.read_text())
    assert (data["format"], data["version"]) == ("memorial-iqa/dataset", 1)
    back = load_dataset(path)
    assert back == ds and dataset_id(back) == dataset_id(ds)


def _write(tmp_path: Path, data: object) -> Path:
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    return path


def test_malformed_files(tmp_path: Path) -> None:
    good = dataset_to_dict(small())
    bad = json.loads(json.dumps(good))
    bad["splits"]["train"][0]["answer"] = "maybe"
    with pytest.raises(DatasetError, match=r"splits\.train\[0\].*answer.*'maybe'"):
        load_dataset(_write(tmp_path, bad))
    bad = json.loads(json.dumps(good))
    bad["splits"]["static"][1]["object"] = "banana"
    with pytest.raises(DatasetError, match=r"splits\.static\[1\]\.object: .*banana"):
        load_dataset(_write(tmp_path, bad))
    bad = json.loads(json.dumps(good))
    bad["splits"]["reordered"][0]["home"] = "home_000"
    with pytest.raises(DatasetError, match=r"splits\.reordered\[0\]\.home: 'home_000' is not a test home"):
        load_dataset(_write(tmp_path, bad))
    with pytest.raises(DatasetError, match=r"version: must be 1 \(got 2\)"):
        load_dataset(_write(tmp_path, {**good, "version": 2}))
    with pytest.raises(DatasetError, match="invalid JSON"):
        (tmp_path / "broken.json").write_text("{")
        load_dataset(tmp_path / "broken.json")
    with pytest.raises(DatasetError, match="cannot read"):
        load_dataset(tmp_path / "missing.json")


def test_generation_arguments_checked() -> None:
    with pytest.raises(DatasetError, match="firmness"):
        generate_dataset(firmness=1.5, **SMALL)
    with pytest.raises(DatasetError, match="at least 1"):
        generate_dataset(train_homes=0)


# -------------------------------------------------------------------------------------- ground truth and habits


@pytest.mark.parametrize("split", SPLITS)
def test_answers_are_true(split: str) -> None:
    ds = small()
    for t in ds.splits[split][::3]:
        arr = task_arrangement(ds, split, t, scene_of(ds, t.home))
        assert true_answer(parse_question(t.question), arr) == t.answer, t
        assert instance_counts(arr)[t.object] == t.counts[t.object]


def test_reordered_follows_habits_static_does_not() -> None:
    ds = small()
    assert dominant_share(ds, "reordered") >= 0.5
    assert dominant_share(ds, "static") <= 0.35
    assert off_habit_share(ds, "reordered") == 0.0
    assert off_habit_share(ds, "static") >= 0.2


def test_firmness_weakens_habits() -> None:
    static = dominant_share(small(0, 1.0), "static")
    shares = [dominant_share(small(0, f), "reordered") for f in (1.0, 0.5, 0.0)]
    assert shares[0] > shares[1] > shares[2]
    assert shares[2] <= 0.35
    assert abs(shares[2] - static) < 0.5 * abs(shares[0] - static)
