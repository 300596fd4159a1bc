"""Early stop by place evidence with ideal eyes: searches that stop once the unseen places are unlikely, and
whether their answers hold, over the dataset's task sequences (no simulation: receptacles and their truth).

Each test home's tasks run in order. A search visits the question's receptacles (all of them; for containment
those of the asked kind), most likely first by the evidence (`services/mapping/places.py`), sees exactly what
each holds, and ends at the first instance for an existence or containment question, or once the chance that
a receptacle not yet visited holds the class is within the risk ε (a count, or an existence "no"), or when all
are visited. What it looked at and found is folded into the evidence. The baseline visits every receptacle
unless an instance ends an existence or containment question (in the same order as without memory: the
scene's). Reported per split, λ and ε: receptacles visited against the baseline's, and answers lost.

The prior π is the presence of each class in each receptacle kind over the training homes' tasks (never the
test homes'; `iqa/training/place_prior.py`), or with `--flat-prior` one rate for all. `--known-habits` is the
ceiling of any memory: each place's presence taken from the habits the split's arrangements are drawn from.

    python benchmarks/place_evidence_sim.py --lambdas 0.25,0.1 --risks 0.1,0.05,0.02,0.01 --json out.json
"""

from __future__ import annotations

import argparse
import json
from collections import Counter, defaultdict
from collections.abc import Callable

import numpy as np
from common import command_line, machine

from iqa.evaluation.dataset import Dataset, Task, generate_dataset, home_scene, split_habits, task_arrangement
from iqa.evaluation.truth import habit_presence
from iqa.training.place_prior import fit_place_prior
from services.mapping.memory import MemorialMap, critical_region
from services.mapping.places import PlaceEvidence, may_stop, mixed_presence
from services.planner.place_prior import PlacePrior
from world.arrangement import Arrangement
from world.scene import Scene
from world.vocabulary import CLASS_NAMES, class_id

MAX_COUNT = 3


SCENES: dict[str, Scene] = {}


def scene_of(ds: Dataset, home: str) -> Scene:
    """A home's scene, loaded once."""
    if home not in SCENES:
        SCENES[home] = home_scene(ds.home(home))
    return SCENES[home]


def answer_of(task: Task, arr: Arrangement, visited: list[str]) -> str:
    """The answer from what the visited receptacles hold."""
    found = [o for o in arr.objects if o.cls == task.object and o.receptacle in visited]
    if task.type == "counting":
        return str(min(len(found), MAX_COUNT))
    return "yes" if found else "no"


def held_at(arr: Arrangement, visited: list[str]) -> dict[str, list[int]]:
    """Per visited receptacle, the classes it holds (what ideal eyes found there)."""
    found: dict[str, list[int]] = {r: [] for r in visited}
    for o in arr.objects:
        if o.receptacle in found:
            found[o.receptacle].append(class_id(o.cls))
    return found


def search(task: Task, arr: Arrangement, order: list[str], stop: Callable[[list[str]], bool] = lambda v: False
           ) -> list[str]:
    """Receptacles visited, in order, until an instance ends an existence or containment question or `stop`
    (given the visited ones) says the rest may be left."""
    visited: list[str] = []
    for r in order:
        if visited and task.type != "contains" and stop(visited):
            break
        visited.append(r)
        if task.type != "counting" and any(o.cls == task.object and o.receptacle == r for o in arr.objects):
            break
    return visited


class EvidenceRule:
    """Place evidence under a prior (mixed with "anywhere" when given): the likely places first, the search
    ending once the rest hold the class with a chance within the risk."""

    def __init__(self, names: tuple[str, ...], lam: float, risk: float, habits: np.ndarray,
                 anywhere: np.ndarray | None) -> None:
        self.names, self.risk, self.habits, self.anywhere = names, risk, habits, anywhere
        self.evidence = PlaceEvidence(names, len(CLASS_NAMES), lam)

    def visit(self, task: Task, arr: Arrangement, asked: list[str], cls: int) -> list[str]:
        p = self.presence()
        rows = {n: i for i, n in enumerate(self.names)}
        order = sorted(asked, key=lambda n: -p[rows[n], cls])
        return search(task, arr, order, lambda v: may_stop(p, cls, [rows[n] for n in asked if n not in v],
                                                            self.risk))

    def presence(self) -> np.ndarray:
        """(R, C) presence of every place: the evidence under the habits' prior, averaged with things anywhere
        if a prior of that is given (`mixed_presence`)."""
        if self.anywhere is None:
            return self.evidence.presence(self.habits)
        return mixed_presence(self.evidence, self.habits, self.anywhere)[0]

    def learn(self, found: dict[str, list[int]]) -> None:
        self.evidence.add_record(found)

    def refresh(self, visited: list[str], asked: Counter[int], threshold: float) -> list[str]:
        """The receptacle not visited this task that most likely holds the classes asked so far (weighted by how
        often each was asked), if that chance exceeds `threshold`: one extra look to keep the memory fresh."""
        total = sum(asked.values())
        if not total:
            return []
        p = self.presence()
        score = {name: sum(k / total * p[i, c] for c, k in asked.items())
                 for i, name in enumerate(self.names) if name not in visited}
        best = max(score, key=score.__getitem__, default=None)
        return [best] if best is not None and score[best] > threshold else []


class KnownHabits:
    """The ceiling of any memory: each place's presence taken from the habits the split's arrangements are
    drawn from (0..3 instances, each placed by habit), the likely places first, the search ending once the rest
    hold the class with a chance within the risk. Nothing is learned."""

    def __init__(self, scene: Scene, presence: np.ndarray, risk: float) -> None:
        self.names, self.presence, self.risk = tuple(r.name for r in scene.receptacles), presence, risk

    def visit(self, task: Task, arr: Arrangement, asked: list[str], cls: int) -> list[str]:
        p, rows = self.presence, {n: i for i, n in enumerate(self.names)}
        order = sorted(asked, key=lambda n: -p[rows[n], cls])
        return search(task, arr, order, lambda v: may_stop(p, cls, [rows[n] for n in asked if n not in v],
                                                            self.risk))

    def learn(self, found: dict[str, list[int]]) -> None:
        """Nothing: the habits are known."""


class ThesisRule:
    """A memorial map (eq. 3.2, one cell per receptacle; a task's map holds what its visited receptacles held,
    zeros elsewhere), the search ending once the critical region's receptacles (eq. 3.4) are seen, from the
    `min_tasks`-th task on (the planner's early_stop_min_tasks)."""

    def __init__(self, names: tuple[str, ...], lam: float, k: float = 3.0, min_tasks: int = 4) -> None:
        self.names, self.lam, self.k, self.min_tasks = names, lam, k, min_tasks
        self.memory = MemorialMap.empty((1, len(names), len(CLASS_NAMES)), lam)

    def visit(self, task: Task, arr: Arrangement, asked: list[str], cls: int) -> list[str]:
        value = self.memory.value()
        region = critical_region(value, cls, self.lam, self.k)[0]
        held = {n for n, inside in zip(self.names, region, strict=True) if inside and n in asked}
        order = sorted(asked, key=lambda n: -value[0, self.names.index(n), cls])
        if self.memory.n < self.min_tasks or not held:
            return search(task, arr, order)
        return search(task, arr, order, lambda v: held <= set(v))

    def learn(self, found: dict[str, list[int]]) -> None:
        seen = np.zeros((1, len(self.names), len(CLASS_NAMES)), dtype=np.float32)
        for r, classes in found.items():
            seen[0, self.names.index(r), classes] = 1.0
        self.memory.add(seen)


Rule = EvidenceRule | ThesisRule | KnownHabits


def home_run(ds: Dataset, split: str, tasks: list[Task], make_rule: Callable[[Scene], Rule],
             refresh: float | None = None) -> tuple[int, int, int]:
    """(receptacles visited, baseline's, answers lost) over one home's sequence under a rule; with `refresh` (an
    evidence rule only) each task ends with one more look where `EvidenceRule.refresh` finds it worth it,
    counted as a visit."""
    scene = scene_of(ds, tasks[0].home)
    kinds = {r.name: r.kind for r in scene.receptacles}
    rule = make_rule(scene)
    visits = base_visits = lost = 0
    classes: Counter[int] = Counter()  # classes of the counts and existence questions asked so far
    for task in tasks:
        arr = task_arrangement(ds, split, task, scene)
        asked = [r.name for r in scene.receptacles if task.type != "contains" or kinds[r.name] == task.container]
        classes.update([class_id(task.object)] if task.type != "contains" else [])
        visited = rule.visit(task, arr, asked, class_id(task.object))
        extra = rule.refresh(visited, classes, refresh) if refresh is not None and isinstance(rule, EvidenceRule) \
            else []
        rule.learn(held_at(arr, visited + extra))
        visits += len(visited) + len(extra)
        base_visits += len(search(task, arr, asked))
        lost += answer_of(task, arr, visited) != task.answer
    return visits, base_visits, lost


def rule_maker(lam: float, risk: float | None, prior: PlacePrior, flat: float | None, mixed: bool,
               anywhere_only: bool = False) -> Callable[[Scene], EvidenceRule | ThesisRule]:
    """The rule of one home, from its scene: the thesis's (risk None) or place evidence under the prior (the
    per-kind habits of other homes, mixed with "anywhere" if `mixed`, or "anywhere" alone)."""
    def make(scene: Scene) -> EvidenceRule | ThesisRule:
        names = tuple(r.name for r in scene.receptacles)
        if risk is None:
            return ThesisRule(names, lam)
        habits, anywhere = prior.tables([r.kind for r in scene.receptacles])
        if flat is not None:
            habits = np.full_like(habits, flat)
        if anywhere_only:
            return EvidenceRule(names, lam, risk, anywhere, None)
        return EvidenceRule(names, lam, risk, habits, anywhere if mixed else None)

    return make


def known_maker(ds: Dataset, split: str, risk: float | None) -> Callable[[Scene], Rule]:
    """The known-habits rule of one home of a split."""
    if risk is None:
        raise SystemExit("--known-habits needs a risk (not --thesis)")
    return lambda scene: KnownHabits(scene, habit_presence(scene, split_habits(scene, split, ds.firmness)), risk)


def main() -> None:
    """Print (and optionally save) the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0, help="dataset seed")
    ap.add_argument("--lambdas", default="0.25,0.1")
    ap.add_argument("--risks", default="0.1,0.05,0.02,0.01")
    ap.add_argument("--flat-prior", type=float, default=None, help="one prior presence for every place")
    ap.add_argument("--splits", default="reordered,static")
    ap.add_argument("--thesis", action="store_true", help="the thesis's rule instead (eq. 3.2 and 3.4, k = 3); "
                    "--risks is not read")
    ap.add_argument("--anywhere-prior", action="store_true", help="no habits of other homes: one prior rate per "
                    "class in any receptacle (what the home's own evidence learns alone)")
    ap.add_argument("--mixed", action="store_true", help="the prior of habits mixed with one of things anywhere, "
                    "by how well each explains the home's evidence")
    ap.add_argument("--known-habits", action="store_true", help="the ceiling of any memory: each place's presence "
                    "from the habits the split's arrangements are drawn from; --lambdas is not read")
    ap.add_argument("--refresh", type=float, default=None, help="after each search, one more look at the "
                    "receptacle most likely to hold the classes asked so far if that chance exceeds this")
    ap.add_argument("--json", help="also write the results to this file")
    args = ap.parse_args()
    ds = generate_dataset(args.seed)
    prior = fit_place_prior(ds)
    rows = []
    for split in args.splits.split(","):
        by_home: dict[str, list[Task]] = defaultdict(list)
        for t in ds.splits[split]:
            by_home[t.home].append(t)
        for lam in (float(v) for v in args.lambdas.split(",")):
            for risk in ([None] if args.thesis else [float(v) for v in args.risks.split(",")]):
                totals = np.zeros(3, dtype=int)
                make = rule_maker(lam, risk, prior, args.flat_prior, args.mixed, args.anywhere_prior)
                if args.known_habits:
                    make = known_maker(ds, split, risk)
                for tasks in by_home.values():
                    totals += home_run(ds, split, sorted(tasks, key=lambda t: t.index), make, args.refresh)
                n = sum(len(t) for t in by_home.values())
                row = {"split": split, "lambda": lam, "risk": risk, "refresh": args.refresh, "tasks": n,
                       "visits": int(totals[0]), "baseline_visits": int(totals[1]),
                       "visit_ratio": round(totals[0] / totals[1], 3), "answers_lost": int(totals[2])}
                rows.append(row)
                rule = "thesis" if risk is None else f"ε={risk:<5g}"
                print(f"{split:9s} λ={lam:<5g} {rule}: {row['visit_ratio']:.3f}× the baseline's receptacle "
                      f"visits, {row['answers_lost']} of {n} answers lost", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"command": command_line(), "machine": machine(), "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
