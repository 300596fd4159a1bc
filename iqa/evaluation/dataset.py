"""IQUAD-style datasets: homes, balanced questions and seeded arrangements in train, reordered and static splits."""

from __future__ import annotations

import hashlib
import json
from collections import Counter
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from iqa.evaluation.truth import true_answer
from services.planner.question import Question, QuestionError, QuestionType, parse_question
from world.arrangement import MAX_COUNT, Arrangement, ArrangementError, sample_arrangement
from world.habits import soften_habits, uniform_habits
from world.kitchen import generate_kitchen
from world.scene import Habits, Scene
from world.versioned import dump_versioned, parse_versioned, read_document
from world.vocabulary import OBJECT_CLASSES, OPENABLE_RECEPTACLES, RECEPTACLE_CLASSES, object_class, receptacle_class

DATASET_FORMAT = "memorial-iqa/dataset"
DATASET_VERSION = 1
TYPES: tuple[QuestionType, ...] = ("existence", "counting", "contains")
SPLITS: tuple[str, ...] = ("train", "reordered", "static")
ANSWERS: dict[str, frozenset[str]] = {
    "existence": frozenset({"yes", "no"}),
    "contains": frozenset({"yes", "no"}),
    "counting": frozenset(str(n) for n in range(MAX_COUNT + 1)),
}
SEED_LIMIT = 2**30  # base arrangement seeds stay below this so that retries never overflow
SEED_STEP = 1000  # retry k of a task uses arrangement seed base + k * SEED_STEP
MAX_TRIES = 400  # arrangement seeds tried before a task is declared impossible
FALLBACK_TRIES = 60  # seeds tried per instance count before a "no" contains question uses fewer instances
MIN_NO_CHANCE = 0.05  # a "no" contains question skips instance counts that would rarely all land elsewhere
MIN_CONTAINS_P = 0.03  # receptacle kinds less likely than this for a class are not asked about
HOME_STREAM, PLAN_STREAM, TASK_STREAM = 1, 2, 3  # keep kitchen, question and arrangement seeds independent
OPENABLE_PATTERN = (True, True, False)  # openable containers in two of every three new contains questions

# Question templates after IQUAD V1 ({a} = object with article, {plural} = plural, {container} = with preposition).
TEMPLATES: dict[str, tuple[str, ...]] = {
    "existence": (
        "Is there {a} in the room?",
        "Is there {a} somewhere nearby?",
        "Is there {a} somewhere in the room?",
        "Please tell me if there is {a} somewhere in the room.",
        "I think {a} is in the room. Is that correct?",
        "Do we have any {plural}?",
    ),
    "counting": (
        "How many {plural} are there in the room?",
        "There are between 0 and 3 {plural} in the room. How many are there?",
        "Count the number of {plural} in this room.",
        "Please tell me how many {plural} there are somewhere in the room?",
        "Please tell me how many {plural} are around here?",
    ),
    "contains": (
        "Is there {a} {container}?",
        "Can you find {a} {container}?",
        "Please tell me if there is {a} {container}?",
        "I think there is {a} {container}. Is that correct?",
    ),
}
OBJECT_PHRASES: dict[str, tuple[str, str]] = {
    "lettuce": ("head of lettuce", "heads of lettuce"),
    "bread": ("loaf of bread", "loaves of bread"),
    "knife": ("knife", "knives"),
    "potato": ("potato", "potatoes"),
    "tomato": ("tomato", "tomatoes"),
}
CONTAINER_PHRASES: dict[str, str] = {
    "sink": "in the sink",
    "stove burner": "on a stove burner",
    "table top": "on the table",
    "garbage can": "in a garbage can",
    "microwave": "in the microwave",
    "fridge": "in the fridge",
    "cabinet": "in a cabinet",
}


class DatasetError(ValueError):
    """A dataset that cannot be generated, or a file that is not a valid dataset."""


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class Task(_Model):
    """One question in one home, answered in the arrangement drawn from `arrangement_seed` with `counts` forced."""

    index: int = Field(ge=0)
    home: str = Field(min_length=1)
    arrangement_seed: int = Field(ge=0)
    counts: dict[str, int] = Field(default_factory=dict)
    question: str = Field(min_length=1)
    type: QuestionType
    object: str
    container: str | None = None
    answer: str
    complementary_of: int | None = Field(default=None, ge=0)

    @field_validator("object")
    @classmethod
    def _known_object(cls, v: str) -> str:
        return object_class(v)

    @field_validator("container")
    @classmethod
    def _known_container(cls, v: str | None) -> str | None:
        return v if v is None else receptacle_class(v)

    @field_validator("counts")
    @classmethod
    def _valid_counts(cls, v: dict[str, int]) -> dict[str, int]:
        for c, n in v.items():
            object_class(c)
            if not 0 <= n <= MAX_COUNT:
                raise ValueError(f"count of {c!r} must be in 0..{MAX_COUNT} (got {n})")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> Task:
        if self.answer not in ANSWERS[self.type]:
            allowed = ", ".join(sorted(ANSWERS[self.type]))
            raise ValueError(f"answer: {self.answer!r} is not a {self.type} answer ({allowed})")
        if (self.container is None) != (self.type != "contains"):
            raise ValueError(f"container: {self.container!r} does not fit a {self.type} question")
        try:
            q = parse_question(self.question)
        except QuestionError as e:
            raise ValueError(f"question: {self.question!r} does not parse: {e.reason}") from None
        if (q.type, q.object, q.container) != (self.type, self.object, self.container):
            raise ValueError(f"question: {self.question!r} parses as {q.type}/{q.object}/{q.container}, "
                             f"not {self.type}/{self.object}/{self.container}")
        return self

    def parsed(self) -> Question:
        """The task's question as the planner sees it."""
        return Question(self.type, self.object, self.container)


class HomeEntry(_Model):
    """A home of the dataset: its scene name, kitchen seed and split."""

    name: str = Field(min_length=1)
    seed: int = Field(ge=0)
    split: Literal["train", "test"]


class Dataset(_Model):
    """Homes and tasks per split; `firmness` softens the habits of the train and reordered arrangements."""

    format: Literal["memorial-iqa/dataset"] = DATASET_FORMAT
    version: Literal[1] = DATASET_VERSION
    seed: int = Field(ge=0)
    firmness: float = Field(ge=0.0, le=1.0)
    homes: tuple[HomeEntry, ...]
    splits: dict[str, tuple[Task, ...]]

    @model_validator(mode="after")
    def _consistent(self) -> Dataset:
        problems = _home_problems(self.homes)
        if set(self.splits) != set(SPLITS):
            problems.append(f"splits: keys must be {', '.join(SPLITS)} (got {', '.join(sorted(self.splits))})")
        split_of = {h.name: h.split for h in self.homes}
        for split, tasks in self.splits.items():
            problems += _task_problems(split, tasks, split_of)
        if problems:
            raise ValueError("\n".join(problems))
        return self

    def home(self, name: str) -> HomeEntry:
        """The home entry of a given name."""
        for h in self.homes:
            if h.name == name:
                return h
        raise KeyError(f"dataset has no home {name!r}")


def _home_problems(homes: tuple[HomeEntry, ...]) -> list[str]:
    out = []
    for what, values in (("name", [h.name for h in homes]), ("seed", [h.seed for h in homes])):
        dup = [v for v, n in Counter(values).items() if n > 1]
        out += [f"homes: duplicate {what} {v!r}" for v in dup]
    return out


def _task_problems(split: str, tasks: tuple[Task, ...], split_of: Mapping[str, str]) -> list[str]:
    """Tasks must name homes of the right split, each home contiguous, indices 0..n-1, pairs valid."""
    want = "train" if split == "train" else "test"
    out: list[str] = []
    by_home: dict[str, list[Task]] = {}
    last = None
    for i, t in enumerate(tasks):
        where = f"splits.{split}[{i}]"
        if split_of.get(t.home) != want:
            out.append(f"{where}.home: {t.home!r} is not a {want} home")
        if t.home != last and t.home in by_home:
            out.append(f"{where}.home: tasks of {t.home!r} are not contiguous")
        by_home.setdefault(t.home, []).append(t)
        last = t.home
    for home, ts in by_home.items():
        out += _sequence_problems(f"splits.{split} ({home})", ts)
    return out


def _sequence_problems(where: str, tasks: list[Task]) -> list[str]:
    if [t.index for t in tasks] != list(range(len(tasks))):
        return [f"{where}: task indices must run 0..{len(tasks) - 1} in order"]
    out = []
    for t in tasks:
        j = t.complementary_of
        if j is None:
            continue
        p = tasks[j] if j < len(tasks) else None
        if p is None or j == t.index or (p.type, p.object, p.container) != (t.type, t.object, t.container):
            out.append(f"{where}[{t.index}].complementary_of: {j} is not the same question")
        elif p.answer == t.answer:
            out.append(f"{where}[{t.index}].complementary_of: {j} has the same answer")
    return out


# -------------------------------------------------------------------------------------- question text


def object_phrase(cls: str, plural: bool = False) -> str:
    """The surface name of an object class ("loaf of bread", "knives")."""
    singular, many = OBJECT_PHRASES.get(cls, (cls, cls + "s"))
    return many if plural else singular


def _with_article(phrase: str) -> str:
    return ("an " if phrase[0] in "aeiou" else "a ") + phrase


def question_text(qtype: str, cls: str, container: str | None, template: int) -> str:
    """The text of a question from one of the IQUAD-like templates of its type."""
    pattern = TEMPLATES[qtype][template]
    return pattern.format(a=_with_article(object_phrase(cls)), plural=object_phrase(cls, plural=True),
                          container=CONTAINER_PHRASES.get(container or "", ""))


# -------------------------------------------------------------------------------------- question plans


@dataclass(frozen=True)
class _Plan:
    """A task before its arrangement is drawn: the question, its answer and the target instance count."""

    type: QuestionType
    object: str
    container: str | None
    answer: str
    text: str
    count: int
    complementary_of: int | None = None


def _kind_shares(scene: Scene, cls: str) -> dict[str, float]:
    """Probability of each receptacle kind for one class under the home's habits."""
    kinds = {r.name: r.kind for r in scene.receptacles}
    out: dict[str, float] = {}
    for name, p in scene.habits[cls].items():
        out[kinds[name]] = out.get(kinds[name], 0.0) + p
    return out


def _pick_container(rng: np.random.Generator, scene: Scene, cls: str, openable: bool) -> str:
    """A receptacle kind plausible for `cls`, openable or not as asked when the home allows it."""
    shares = _kind_shares(scene, cls)
    cands = [k for k in RECEPTACLE_CLASSES if shares.get(k, 0.0) >= MIN_CONTAINS_P]
    if not cands:
        raise DatasetError(f"home {scene.name!r}: no receptacle kind is plausible for a {cls}")
    group = [k for k in cands if (k in OPENABLE_RECEPTACLES) == openable] or cands
    return group[int(rng.integers(len(group)))]


def _object_cycle(rng: np.random.Generator) -> Iterator[str]:
    """The 13 object classes over and over, in an order drawn once per home."""
    order = [OBJECT_CLASSES[i] for i in rng.permutation(len(OBJECT_CLASSES))]
    while True:
        yield from order


def _answer(qtype: str, k: int, yes_first: bool, offset: int) -> str:
    """The k-th answer of a type: yes/no alternating, counts cycling 0..3."""
    if qtype == "counting":
        return str((k + offset) % (MAX_COUNT + 1))
    return "yes" if (k % 2 == 0) == yes_first else "no"


def _target_count(rng: np.random.Generator, qtype: str, answer: str) -> int:
    """Instances of the asked class: the answer itself, 1..3 for yes, 0 (existence) or 0..3 (contains) for no."""
    if qtype == "counting":
        return int(answer)
    if answer == "yes":
        return int(rng.integers(1, MAX_COUNT + 1))
    return 0 if qtype == "existence" else int(rng.integers(0, MAX_COUNT + 1))


def _plan_home(rng: np.random.Generator, scene: Scene, n_tasks: int) -> list[_Plan]:
    """Balanced questions for one home: types round robin, answers balanced, some complementary pairs."""
    order = [TYPES[i] for i in rng.permutation(len(TYPES))]
    objects = _object_cycle(rng)
    yes_first = {t: bool(rng.integers(2)) for t in TYPES}
    offset = int(rng.integers(MAX_COUNT + 1))
    seen: Counter[str] = Counter()
    previous: dict[str, int] = {}
    plans: list[_Plan] = []
    n_contains = 0
    for i in range(n_tasks):
        t = order[i % len(TYPES)]
        k = seen[t]
        seen[t] += 1
        answer = _answer(t, k, yes_first[t], offset)
        if t != "counting" and k % 4 == 1:  # pairs (0, 1), (4, 5), ... of a yes/no type are complementary
            j = previous[t]
            plans[j] = replace(plans[j], complementary_of=i)
            plans.append(replace(plans[j], answer=answer, count=_target_count(rng, t, answer), complementary_of=j))
        else:
            cls = next(objects)
            container = None
            if t == "contains":
                container = _pick_container(rng, scene, cls, OPENABLE_PATTERN[n_contains % len(OPENABLE_PATTERN)])
                n_contains += 1
            text = question_text(t, cls, container, int(rng.integers(len(TEMPLATES[t]))))
            plans.append(_Plan(t, cls, container, answer, text, _target_count(rng, t, answer)))
        previous[t] = i
    return plans


# -------------------------------------------------------------------------------------- arrangements


def split_habits(scene: Scene, split: str, firmness: float) -> Habits:
    """Habits the arrangements of a split follow: softened home habits, or uniform for static."""
    if split not in SPLITS:
        raise DatasetError(f"unknown split {split!r}; known: {', '.join(SPLITS)}")
    return uniform_habits(scene) if split == "static" else soften_habits(scene.habits, firmness)


def _kind_probability(scene: Scene, habits: Habits, cls: str, kind: str) -> float:
    """Probability that one instance of `cls` is drawn into a receptacle of `kind` under `habits`."""
    kinds = {r.name: r.kind for r in scene.receptacles}
    dist = habits[cls]
    total = sum(dist.values())
    return sum(p for name, p in dist.items() if kinds[name] == kind) / total if total > 0 else 0.0


def _count_options(scene: Scene, plan: _Plan, habits: Habits) -> list[tuple[int, int]]:
    """(instance count, seeds to try) in order; a "no" contains question falls back to fewer instances."""
    if plan.type != "contains" or plan.answer != "no" or plan.count == 0:
        return [(plan.count, MAX_TRIES)]
    p = _kind_probability(scene, habits, plan.object, plan.container or "")
    likely = [n for n in range(plan.count, 0, -1) if (1.0 - p) ** n >= MIN_NO_CHANCE]
    return [(n, FALLBACK_TRIES) for n in likely] + [(0, 1)]


def _realise(scene: Scene, plan: _Plan, habits: Habits, base_seed: int) -> tuple[int, int, Arrangement]:
    """The first arrangement seed (base, base + SEED_STEP, ...) whose true answer is the planned one."""
    question = parse_question(plan.text)
    if (question.type, question.object, question.container) != (plan.type, plan.object, plan.container):
        raise DatasetError(f"question {plan.text!r} parses as {question}, not {plan.type}/{plan.object}")
    attempt = 0
    for n, tries in _count_options(scene, plan, habits):
        for _ in range(tries):
            seed = base_seed + SEED_STEP * attempt
            attempt += 1
            try:
                arr = sample_arrangement(scene, seed, habits=habits, counts={plan.object: n})
            except ArrangementError:
                continue
            if true_answer(question, arr) == plan.answer:
                return seed, n, arr
    raise DatasetError(f"home {scene.name!r}: no arrangement answers {plan.text!r} with {plan.answer!r} "
                       f"after {attempt} seeds")


def _derived_seed(*words: int) -> int:
    """A seed below SEED_LIMIT derived from the dataset seed and a stream's words."""
    return int(np.random.SeedSequence(list(words)).generate_state(1, np.uint64)[0] % SEED_LIMIT)


def _home_tasks(seed: int, home_index: int, scene: Scene, split: str, plans: list[_Plan],
                habits: Habits) -> list[Task]:
    """The tasks of one home in one split, each with a verified arrangement seed."""
    out = []
    for i, p in enumerate(plans):
        base = _derived_seed(seed, TASK_STREAM, home_index, SPLITS.index(split), i)
        arr_seed, n, _ = _realise(scene, p, habits, base)
        out.append(Task(index=i, home=scene.name, arrangement_seed=arr_seed, counts={p.object: n},
                        question=p.text, type=p.type, object=p.object, container=p.container,
                        answer=p.answer, complementary_of=p.complementary_of))
    return out


def _homes(seed: int, train_homes: int, test_homes: int) -> tuple[HomeEntry, ...]:
    """Training homes first, then test homes; distinct kitchen seeds derived from the dataset seed."""
    homes = tuple(HomeEntry(name=f"home_{i:03d}", seed=_derived_seed(seed, HOME_STREAM, i),
                            split="train" if i < train_homes else "test")
                  for i in range(train_homes + test_homes))
    if len({h.seed for h in homes}) < len(homes):
        raise DatasetError(f"dataset seed {seed}: two homes drew the same kitchen seed")
    return homes


def generate_dataset(seed: int = 0, train_homes: int = 25, test_homes: int = 5, tasks_per_home: int = 32,
                     firmness: float = 1.0) -> Dataset:
    """A dataset drawn deterministically from `seed`: train tasks, then reordered and static test tasks."""
    if seed < 0:
        raise DatasetError(f"seed must be >= 0 (got {seed})")
    if train_homes < 1 or test_homes < 1 or tasks_per_home < 1:
        raise DatasetError("train_homes, test_homes and tasks_per_home must be at least 1")
    if not 0.0 <= firmness <= 1.0:
        raise DatasetError(f"firmness must be in 0..1 (got {firmness:g})")
    homes = _homes(seed, train_homes, test_homes)
    splits: dict[str, list[Task]] = {s: [] for s in SPLITS}
    for i, entry in enumerate(homes):
        scene = home_scene(entry)
        plans = _plan_home(np.random.default_rng([seed, PLAN_STREAM, i]), scene, tasks_per_home)
        for split in (("train",) if entry.split == "train" else ("reordered", "static")):
            splits[split] += _home_tasks(seed, i, scene, split, plans, split_habits(scene, split, firmness))
    return Dataset(seed=seed, firmness=firmness, homes=homes, splits={k: tuple(v) for k, v in splits.items()})


# -------------------------------------------------------------------------------------- regeneration


def home_scene(entry: HomeEntry) -> Scene:
    """The kitchen of a home entry."""
    return generate_kitchen(entry.seed, entry.name)


def task_arrangement(ds: Dataset, split: str, task: Task, scene: Scene | None = None) -> Arrangement:
    """The arrangement of one task, regenerated from its home, split habits, seed and counts."""
    scene = scene if scene is not None else home_scene(ds.home(task.home))
    return sample_arrangement(scene, task.arrangement_seed, habits=split_habits(scene, split, ds.firmness),
                              counts=task.counts)


# -------------------------------------------------------------------------------------- files


def dataset_to_dict(ds: Dataset) -> dict[str, Any]:
    """The plain (JSON-able) dictionary of a dataset, including format and version."""
    return dump_versioned(ds, DATASET_FORMAT, DATASET_VERSION)


def dataset_from_dict(d: Any, source: str = "<dict>") -> Dataset:
    """Validate a dataset dictionary, raising DatasetError naming the bad field."""
    return parse_versioned(d, Dataset, DATASET_FORMAT, DATASET_VERSION, f"dataset {source}", DatasetError)


def dataset_json(ds: Dataset) -> str:
    """The canonical JSON text of a dataset file."""
    return json.dumps(dataset_to_dict(ds), indent=1) + "\n"


def save_dataset(ds: Dataset, path: str | Path) -> None:
    """Write a dataset file (JSON)."""
    Path(path).write_text(dataset_json(ds))


def load_dataset(path: str | Path) -> Dataset:
    """Read and validate a dataset file, raising DatasetError."""
    data = read_document(path, "dataset", DatasetError, json.loads, json.JSONDecodeError, "JSON")
    return dataset_from_dict(data, source=str(path))


def dataset_id(ds: Dataset) -> str:
    """A short content hash of a dataset (12 hex digits)."""
    canonical = json.dumps(dataset_to_dict(ds), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()[:12]
