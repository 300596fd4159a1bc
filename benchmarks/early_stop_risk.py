"""How often early stop could be right at all: the dataset's truth with a perfect memory, per λ.

For every task of a split, the memorial map is built from the true arrangements of the home's earlier
tasks (each receptacle one cell; a class "there" = 1), with the same `MemorialMap` and
`critical_region` the robot uses. Early stop then searches exactly the receptacles of the target's
critical region (for containment: those of the asked kind) and answers from what they hold. This is the
best early stop can do with perfect perception and a memory of every past arrangement: the robot's own
memory holds only what it saw, so its early stops are right at most this often.

Reported per λ and per block of task positions: how often early stop can fire (the region is not
empty), how often it is then right, and the share of the question's receptacles it leaves unsearched.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from dataclasses import dataclass

import numpy as np
from common import command_line, machine

from iqa.evaluation.dataset import Dataset, Task, generate_dataset, home_scene, task_arrangement
from services.mapping.memory import MemorialMap, critical_region
from world.arrangement import Arrangement
from world.vocabulary import CLASS_NAMES, class_id


@dataclass
class Tally:
    """Counts over the tasks of one block: asked, early stop possible, right when fired, receptacles skipped."""

    tasks: int = 0
    fired: int = 0
    right: int = 0
    skipped: float = 0.0

    def add(self, other: Tally) -> None:
        """Fold in another block's counts."""
        self.tasks += other.tasks
        self.fired += other.fired
        self.right += other.right
        self.skipped += other.skipped

    def row(self) -> dict[str, float]:
        """Rates of the block."""
        return {"tasks": self.tasks, "fire_rate": self.fired / max(self.tasks, 1),
                "accuracy_when_fired": self.right / self.fired if self.fired else float("nan"),
                "skipped_share_when_fired": self.skipped / self.fired if self.fired else float("nan")}


def presence(arr: Arrangement, receptacles: list[str]) -> np.ndarray:
    """(1, R, C) map: 1 where a receptacle holds at least one object of the class."""
    probs = np.zeros((1, len(receptacles), len(CLASS_NAMES)), dtype=np.float32)
    for o in arr.objects:
        probs[0, receptacles.index(o.receptacle), class_id(o.cls)] = 1.0
    return probs


def early_stop_answer(task: Task, arr: Arrangement, searched: set[str]) -> str:
    """The answer from the objects in the searched receptacles alone."""
    found = [o for o in arr.objects if o.cls == task.object and o.receptacle in searched]
    if task.type == "counting":
        return str(min(len(found), 3))
    return "yes" if found else "no"


def home_tallies(ds: Dataset, split: str, tasks: list[Task], lam: float, k: float, block: int
                 ) -> dict[int, Tally]:
    """Tally of one home's tasks in order, per block of task positions."""
    scene = home_scene(ds.home(tasks[0].home))
    receptacles = [r.name for r in scene.receptacles]
    kinds = {r.name: r.kind for r in scene.receptacles}
    memory = MemorialMap.empty((1, len(receptacles), len(CLASS_NAMES)), lam)
    out: dict[int, Tally] = defaultdict(Tally)
    for pos, task in enumerate(tasks):
        arr = task_arrangement(ds, split, task, scene)
        asked = [r for r in receptacles if task.type != "contains" or kinds[r] == task.container]
        region = critical_region(memory.value(), class_id(task.object), lam, k)[0]
        searched = {r for r, inside in zip(receptacles, region, strict=True) if inside and r in asked}
        tally = out[pos // block]
        tally.tasks += 1
        if searched:
            tally.fired += 1
            tally.right += early_stop_answer(task, arr, searched) == task.answer
            tally.skipped += 1.0 - len(searched) / len(asked)
        memory.add(presence(arr, receptacles))
    return out


def main() -> None:
    """Print (and optionally save) the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0, help="dataset seed")
    ap.add_argument("--lambdas", default="0.75,0.5,0.25,0.1")
    ap.add_argument("--k", type=float, default=3.0, help="duration constant of the critical region")
    ap.add_argument("--block", type=int, default=8, help="task positions per row")
    ap.add_argument("--json", help="also write the results to this file")
    args = ap.parse_args()
    ds = generate_dataset(args.seed)
    results = []
    for split in ("reordered", "static"):
        by_home: dict[str, list[Task]] = defaultdict(list)
        for t in ds.splits[split]:
            by_home[t.home].append(t)
        for lam in (float(v) for v in args.lambdas.split(",")):
            total: dict[int, Tally] = defaultdict(Tally)
            for tasks in by_home.values():
                for b, t in home_tallies(ds, split, sorted(tasks, key=lambda t: t.index), lam, args.k,
                                         args.block).items():
                    total[b].add(t)
            for b, t in sorted(total.items()):
                row = {"split": split, "lambda": lam, "positions": f"{b * args.block}-{(b + 1) * args.block - 1}",
                       **t.row()}
                results.append(row)
                print(f"{split:9s} λ={lam:<5g} tasks {row['positions']:>5s}: fires {row['fire_rate']:.2f}, "
                      f"right when fired {row['accuracy_when_fired']:.3f}, "
                      f"receptacles skipped {row['skipped_share_when_fired']:.2f} ({t.tasks} tasks)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"command": command_line(), "machine": machine(), "k": args.k, "rows": results}, f, indent=1)


if __name__ == "__main__":
    main()
