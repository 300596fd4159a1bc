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
test homes'), or with `--flat-prior` one rate for all.

    python benchmarks/place_evidence_sim.py --lambdas 0.25,0.1 --risks 0.1,0.05,0.02,0.01 --json out.json
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict

import numpy as np
from common import command_line, machine

from iqa.evaluation.dataset import Dataset, Task, generate_dataset, home_scene, task_arrangement
from services.mapping.memory import MemorialMap, critical_region
from services.mapping.places import PlaceEvidence, may_stop, mixed_prior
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


def kind_prior(ds: Dataset) -> dict[tuple[str, str], float]:
    """(class, receptacle kind) -> share of the training tasks' receptacles of that kind holding the class."""
    held: dict[tuple[str, str], int] = defaultdict(int)
    seen: dict[str, int] = defaultdict(int)
    for task in ds.splits["train"]:
        scene = scene_of(ds, task.home)
        arr = task_arrangement(ds, "train", task, scene)
        for r in scene.receptacles:
            seen[r.kind] += 1
        for cls, rec in {(o.cls, o.receptacle) for o in arr.objects}:
            held[(cls, scene.receptacle(rec).kind)] += 1
    return {(cls, kind): held[(cls, kind)] / n for kind, n in seen.items() for cls in CLASS_NAMES}


def anywhere_rates(ds: Dataset) -> dict[str, float]:
    """class -> share of all the training tasks' receptacles holding it (a home that keeps it anywhere)."""
    held: dict[str, int] = defaultdict(int)
    seen = 0
    for task in ds.splits["train"]:
        scene = scene_of(ds, task.home)
        seen += len(scene.receptacles)
        for cls, _ in {(o.cls, o.receptacle) for o in task_arrangement(ds, "train", task, scene).objects}:
            held[cls] += 1
    return {cls: held[cls] / seen for cls in CLASS_NAMES}


def answer_of(task: Task, arr: Arrangement, visited: list[str]) -> str:
    """The answer from what the visited receptacles hold."""
    found = [o for o in arr.objects if o.cls == task.object and o.receptacle in visited]
    if task.type == "counting":
        return str(min(len(found), MAX_COUNT))
    return "yes" if found else "no"


def search(task: Task, arr: Arrangement, order: list[str], stop) -> list[str]:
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


def stop_rule(presence: np.ndarray, cls: int, names: tuple[str, ...], asked: list[str], risk: float):
    """Whether a search that visited some receptacles may leave the rest of the asked ones (P_miss <= risk)."""
    def unlikely_rest(visited: list[str]) -> bool:
        return may_stop(presence, cls, [names.index(n) for n in asked if n not in visited], risk)

    return unlikely_rest


def thesis_run(ds: Dataset, split: str, tasks: list[Task], lam: float, k: float = 3.0,
               min_tasks: int = 4) -> tuple[int, int, int]:
    """The same over the thesis's rule: a memorial map (eq. 3.2, one cell per receptacle; a task's map holds
    what its visited receptacles held, zeros elsewhere), the search ending once the critical region's
    receptacles (eq. 3.4) are seen, from the `min_tasks`-th task on (the planner's early_stop_min_tasks)."""
    scene = scene_of(ds, tasks[0].home)
    names = tuple(r.name for r in scene.receptacles)
    kinds = {r.name: r.kind for r in scene.receptacles}
    memory = MemorialMap.empty((1, len(names), len(CLASS_NAMES)), lam)
    visits = base_visits = lost = 0
    for task in tasks:
        arr = task_arrangement(ds, split, task, scene)
        asked = [n for n in names if task.type != "contains" or kinds[n] == task.container]
        base = search(task, arr, asked, lambda v: False)
        cls = class_id(task.object)
        value = memory.value()[0, :, cls]
        region = critical_region(memory.value(), cls, lam, k)[0]
        held = {n for n, inside in zip(names, region, strict=True) if inside and n in asked}
        order = sorted(asked, key=lambda n: -value[names.index(n)])
        fires = memory.n >= min_tasks and bool(held)
        visited = search(task, arr, order, (lambda v, held=held: held <= set(v)) if fires else (lambda v: False))
        seen = np.zeros((1, len(names), len(CLASS_NAMES)), dtype=np.float32)
        for o in arr.objects:
            if o.receptacle in visited:
                seen[0, names.index(o.receptacle), class_id(o.cls)] = 1.0
        memory.add(seen)
        visits += len(visited)
        base_visits += len(base)
        lost += answer_of(task, arr, visited) != task.answer
    return visits, base_visits, lost


def home_run(ds: Dataset, split: str, tasks: list[Task], lam: float, risk: float | None,
             prior_of: dict[tuple[str, str], float], mix: dict[str, float] | None = None) -> tuple[int, int, int]:
    """(receptacles visited, baseline's, answers lost) over one home's sequence; risk None: the baseline."""
    scene = scene_of(ds, tasks[0].home)
    names = tuple(r.name for r in scene.receptacles)
    kinds = {r.name: r.kind for r in scene.receptacles}
    prior = np.array([[prior_of.get((c, kinds[n]), 0.0) for c in CLASS_NAMES] for n in names])
    anywhere = None if mix is None else np.tile([mix.get(c, 0.0) for c in CLASS_NAMES], (len(names), 1))
    ev = PlaceEvidence(names, len(CLASS_NAMES), lam)
    visits = base_visits = lost = 0
    for task in tasks:
        arr = task_arrangement(ds, split, task, scene)
        asked = [n for n in names if task.type != "contains" or kinds[n] == task.container]
        base = search(task, arr, asked, lambda v: False)
        cls = class_id(task.object)
        if risk is None:
            visited = base
        else:
            p = ev.presence(mixed_prior(ev, prior, anywhere)[0] if anywhere is not None else prior)
            order = sorted(asked, key=lambda n: -p[names.index(n), cls])
            visited = search(task, arr, order, stop_rule(p, cls, names, asked, risk))
        found: dict[str, list[int]] = defaultdict(list)
        for o in arr.objects:
            if o.receptacle in visited:
                found[o.receptacle].append(class_id(o.cls))
        ev.add(visited, found)
        visits += len(visited)
        base_visits += len(base)
        lost += answer_of(task, arr, visited) != task.answer
    return visits, base_visits, lost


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
    ap.add_argument("--mixed", action="store_true", help="the prior of habits mixed with one of things anywhere, "
                    "by how well each explains the home's evidence")
    ap.add_argument("--json", help="also write the results to this file")
    args = ap.parse_args()
    ds = generate_dataset(args.seed)
    prior_of = kind_prior(ds)
    if args.flat_prior is not None:
        prior_of = {key: args.flat_prior for key in prior_of}
    mix = anywhere_rates(ds) if args.mixed else None
    rows = []
    for split in args.splits.split(","):
        by_home: dict[str, list[Task]] = defaultdict(list)
        for t in ds.splits[split]:
            by_home[t.home].append(t)
        for lam in (float(v) for v in args.lambdas.split(",")):
            for risk in ([None] if args.thesis else [float(v) for v in args.risks.split(",")]):
                totals = np.zeros(3, dtype=int)
                for tasks in by_home.values():
                    ordered = sorted(tasks, key=lambda t: t.index)
                    totals += (thesis_run(ds, split, ordered, lam) if risk is None
                               else home_run(ds, split, ordered, lam, risk, prior_of, mix))
                n = sum(len(t) for t in by_home.values())
                row = {"split": split, "lambda": lam, "risk": risk, "tasks": n, "visits": int(totals[0]),
                       "baseline_visits": int(totals[1]), "visit_ratio": round(totals[0] / totals[1], 3),
                       "answers_lost": int(totals[2])}
                rows.append(row)
                rule = "thesis" if risk is None else f"ε={risk:<5g}"
                print(f"{split:9s} λ={lam:<5g} {rule}: {row['visit_ratio']:.3f}× the baseline's receptacle "
                      f"visits, {row['answers_lost']} of {n} answers lost", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"command": command_line(), "machine": machine(), "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
