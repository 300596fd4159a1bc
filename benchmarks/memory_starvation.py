"""What the robot's memory never saw: instances outside the critical region, and whether it could have known.

Over a bench run's stored task maps (`iqa bench --out RUN`: `RUN/dataset.json`, `RUN/memory/*.sqlite`), for
every counting and existence task with at least `--min-tasks` finished tasks in memory: do the receptacles that
hold the class's critical region (eq. 3.4, from the same task maps folded as the robot folded them; held as the
planner's `HomeLayout.region_holders` takes it) hold all its true instances? For each receptacle outside it:
how many earlier arrangements of the home put the class there, and how many of those tasks' maps recorded it
(the robot looked in while it was there). `--horizons λ:k,...` also folds the same task maps with other λ and
k: a memory that forgets more slowly keeps old sightings longer, but cannot hold a sighting that never happened.

And, from each stored task's record of where it looked (`found` in its meta, receptacle -> classes found), how
long each (class, receptacle) goes unseen along the sequence: for every receptacle that some arrangement of the
home gives the class, how many of those placements a task saw (it looked into the receptacle while the class
was there) and the longest run of consecutive tasks that did not look into it.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, field
from pathlib import Path

from common import command_line, machine

from iqa.evaluation.dataset import Dataset, home_scene, load_dataset, task_arrangement
from services.mapping.memory import MemorialMap, critical_region
from services.mapping.store import MemoryStore
from services.planner.layout import HomeLayout
from world.vocabulary import class_id

RECORDED = 0.5  # a task map that gives the class this much somewhere in a receptacle's cells recorded it
MARGIN = 0.25  # m: the planner's default region_margin


@dataclass
class Outside:
    """One instance's receptacle outside the region: where, and what the home's history held."""

    home: str
    task: int
    object: str
    receptacle: str
    placed_before: list[int]  # earlier tasks whose arrangement put the class there
    recorded: list[int]  # ...of which the task map recorded it


@dataclass
class Tally:
    """Tasks judged and those with an instance outside the region, per memory (λ, k)."""

    judged: int = 0
    outside: int = 0
    found: list[Outside] = field(default_factory=list)


def home_tallies(ds: Dataset, split: str, store: MemoryStore, home: str, memories: list[tuple[float, float]],
                 min_tasks: int) -> dict[tuple[float, float], Tally]:
    """Fold one home's task maps in order under each (λ, k) and judge its counting and existence tasks."""
    scene = home_scene(ds.home(home))
    layout = HomeLayout(scene)
    names = [r.name for r in scene.receptacles]
    spec = store.home(home).spec
    sequence = {t.index: t for t in ds.splits[split] if t.home == home}
    records = store.tasks(home)
    arrangements = [task_arrangement(ds, split, sequence[r.meta["index"]], scene) for r in records]
    folded = {m: MemorialMap.empty(records[0].probs.shape, m[0]) for m in memories} if records else {}
    out = {m: Tally() for m in memories}
    for pos, (rec, arr) in enumerate(zip(records, arrangements, strict=True)):
        task = sequence[rec.meta["index"]]
        instances = [o for o in arr.objects if o.cls == task.object]
        if task.type in ("counting", "existence") and pos >= min_tasks and instances:
            for m in memories:
                region = critical_region(folded[m].value(), class_id(task.object), m[0], m[1])
                holders = layout.region_holders(region, names, spec, MARGIN)
                missed = sorted({o.receptacle for o in instances if o.receptacle not in holders})
                out[m].judged += 1
                out[m].outside += bool(missed)
                for name in missed:
                    cells = layout.receptacle_cells(name, spec)
                    placed = [i for i in range(pos) if any(o.cls == task.object and o.receptacle == name
                                                           for o in arrangements[i].objects)]
                    seen = [i for i in placed
                            if float(records[i].probs[..., class_id(task.object)][cells].max(initial=0.0)) > RECORDED]
                    out[m].found.append(Outside(home, task.index, task.object, name, placed, seen))
        for m in memories:
            folded[m].add(rec.probs, rec.coverage)
    return out


@dataclass
class Unseen:
    """One (class, receptacle) the home's arrangements use: how often it was there, seen there, and the longest
    run of tasks that did not look into the receptacle."""

    home: str
    object: str
    receptacle: str
    placed: int
    seen: int
    longest_unseen: int


def unseen_pairs(ds: Dataset, split: str, store: MemoryStore, home: str) -> list[Unseen] | None:
    """Per (class, receptacle) placed at least once in the home's stored sequence, from the tasks' records of
    where they looked (None if the store's tasks keep none)."""
    scene = home_scene(ds.home(home))
    sequence = {t.index: t for t in ds.splits[split] if t.home == home}
    metas = store.metas(home)
    if not metas or any("found" not in m for m in metas):
        return None
    arrangements = [task_arrangement(ds, split, sequence[m["index"]], scene) for m in metas]
    out = []
    for cls, name in sorted({(o.cls, o.receptacle) for arr in arrangements for o in arr.objects}):
        there = [any(o.cls == cls and o.receptacle == name for o in arr.objects) for arr in arrangements]
        looked = [name in m["found"] for m in metas]
        longest = run = 0
        for saw in looked:
            run = 0 if saw else run + 1
            longest = max(longest, run)
        out.append(Unseen(home, cls, name, sum(there), sum(t and s for t, s in zip(there, looked, strict=True)),
                          longest))
    return out


def print_unseen(pairs: list[Unseen], tasks: int) -> dict[str, float]:
    """The summary of the unseen pairs over a store's homes, printed and returned."""
    placed, seen = sum(p.placed for p in pairs), sum(p.seen for p in pairs)
    runs = sorted(p.longest_unseen for p in pairs)
    summary = {"pairs": len(pairs), "placements": placed, "seen": seen, "seen_share": round(seen / placed, 3),
               "longest_unseen_mean": round(sum(runs) / len(runs), 2), "longest_unseen_median": runs[len(runs) // 2],
               "longest_unseen_max": runs[-1], "pairs_unseen_over_half": sum(r > tasks / 2 for r in runs)}
    print(f"  where the classes were: {len(pairs)} (class, receptacle) pairs, {placed} placements, {seen} seen "
          f"({summary['seen_share']:.1%}); the longest run of tasks not looking into the receptacle: mean "
          f"{summary['longest_unseen_mean']}, median {summary['longest_unseen_median']}, max "
          f"{summary['longest_unseen_max']} of {tasks}; {summary['pairs_unseen_over_half']} pairs unseen for more "
          f"than half the sequence")
    return summary


def parse_memories(text: str, default: tuple[float, float]) -> list[tuple[float, float]]:
    """`λ:k,...` as pairs, the run's own first."""
    pairs = [default]
    for item in (v for v in text.split(",") if v.strip()):
        lam, k = item.split(":")
        pairs.append((float(lam), float(k)))
    return list(dict.fromkeys(pairs))


def main() -> None:
    """Print (and optionally save) the tallies."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="an iqa bench output folder")
    ap.add_argument("--split", default="reordered")
    ap.add_argument("--k", type=float, default=3.0, help="the run's duration constant")
    ap.add_argument("--horizons", default="", help="other memories, λ:k comma-separated")
    ap.add_argument("--min-tasks", type=int, default=4, help="tasks in memory before a task is judged")
    ap.add_argument("--json", help="also write the results to this file")
    args = ap.parse_args()
    ds = load_dataset(args.run / "dataset.json")
    results = []
    for path in sorted((args.run / "memory").glob(f"{args.split}--*.sqlite")):
        with MemoryStore(path) as store:
            homes = store.homes()
            lam = float(store.tasks(homes[0])[0].meta["settings"]["decay_lambda"]) if homes else 0.5
            memories = parse_memories(args.horizons, (lam, args.k))
            total = {m: Tally() for m in memories}
            unseen: list[Unseen] | None = []
            for home in homes:
                for m, t in home_tallies(ds, args.split, store, home, memories, args.min_tasks).items():
                    total[m].judged += t.judged
                    total[m].outside += t.outside
                    total[m].found += t.found
                pairs = unseen_pairs(ds, args.split, store, home)
                unseen = None if pairs is None or unseen is None else unseen + pairs
            tasks = max((store.count(h) for h in homes), default=0)
        print(f"{path.name}:")
        for (lam, k), t in total.items():
            print(f"  λ={lam:g} k={k:g}: {t.outside} of {t.judged} counting/existence tasks have an instance "
                  f"outside the critical region")
        own = total[memories[0]]
        placed = sum(bool(o.placed_before) for o in own.found)
        recorded = sum(bool(o.recorded) for o in own.found)
        print(f"  of their {len(own.found)} receptacles, {placed} held the class in an earlier arrangement, "
              f"{recorded} in a task map")
        for o in own.found:
            print(f"    {o.home} t{o.task} {o.object} at {o.receptacle}: there in tasks {o.placed_before or '-'}, "
                  f"recorded in {o.recorded or '-'}")
        summary = print_unseen(unseen, tasks) if unseen else None
        if summary is None:
            print("  (its tasks keep no record of where they looked: no unseen runs)")
        results.append({"store": path.name, "tallies": [{"lambda": m[0], "k": m[1], "judged": t.judged,
                                                          "outside": t.outside} for m, t in total.items()],
                        "outside": [o.__dict__ for o in own.found], "unseen": summary,
                        "unseen_pairs": [p.__dict__ for p in unseen or []]})
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"command": command_line(), "machine": machine(), "results": results}, f, indent=1)


if __name__ == "__main__":
    main()
