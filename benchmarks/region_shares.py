"""How widely the memory's critical regions spread, and how early stop fared by spread, in an `iqa bench` run.

For every existence and counting task of a run's memorial stores (`RUN/memory/`), the memory the task
started from is rebuilt (the earlier task maps folded in, as `iqa replay` does) and the receptacles
holding the target's critical region are counted, as the planner counts them (`HomeLayout.region_holders`).
Joined with the run's episodes: per question type and holder share, the tasks, how often early stop
fired and how often it was then right. The share past which a class "goes anywhere" (the planner's
`count_region_share` and `existence_region_share`) is read from this table.

    .venv/bin/python benchmarks/region_shares.py runs/t32-gate [--tasks]
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

from common import command_line

from iqa.evaluation.dataset import Task, load_dataset
from iqa.evaluation.localstack import home_grids
from iqa.evaluation.replay import config_from, stores
from services.mapping.memory import MemorialMap, critical_region
from services.mapping.settings import MappingSettings
from services.mapping.store import MemoryStore
from services.planner.layout import HomeLayout
from world.scene import Scene
from world.vocabulary import class_id

Row = tuple[str, str, str, int, str, int, int, bool, bool]  # config split home index type holders of fired right


def home_rows(store: MemoryStore, home: str, scene: Scene, tasks: dict[int, Task], episodes: dict) -> list[Row]:
    """One row per existence or counting task of a home past the policy's `early_stop_min_tasks`."""
    layout = HomeLayout(scene)
    spec, _ = home_grids(MappingSettings(), scene.room.size_x, scene.room.size_y)
    names = list(layout.viewpoints)
    records = store.tasks(home)
    out: list[Row] = []
    if not records:
        return out
    cfg = config_from(records[0].meta["settings"])
    policy = cfg.planner_settings()
    memory = MemorialMap.empty(store.home(home).map_shape, cfg.decay_lambda, cfg.decay_mode)
    for record in records:
        task = tasks[record.meta["index"]]
        episode = episodes.get((record.meta["config"], home, task.index))
        if memory.n >= policy.early_stop_min_tasks and task.type != "contains" and episode is not None:
            region = critical_region(memory.value(), class_id(task.object), cfg.decay_lambda, policy.k)
            holders = layout.region_holders(region, names, spec, policy.region_margin)
            out.append((record.meta["config"], episode["split"], home, task.index, task.type,
                        len(holders), len(names), episode["early_stop"],
                        episode["answer"] == episode["truth"]))
        memory.add(record.probs, record.coverage)
    return out


def run_rows(run: Path) -> list[Row]:
    """The rows of every store of a run."""
    from iqa.evaluation.dataset import home_scene

    ds = load_dataset(run / "dataset.json")
    episodes = json.loads((run / "episodes.json").read_text())
    rows: list[Row] = []
    for split in ("reordered", "static"):
        by_home: dict[str, dict[int, Task]] = defaultdict(dict)
        for t in ds.splits[split]:
            by_home[t.home][t.index] = t
        split_episodes = {(e["config"], e["home"], e["index"]): e for e in episodes if e["split"] == split}
        for path in stores(run, split):
            with MemoryStore(path) as store:
                for home in store.homes():
                    rows += home_rows(store, home, home_scene(ds.home(home)), by_home[home], split_episodes)
    return rows


def main() -> None:
    """Print the table (and with --tasks every row)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="an iqa bench output folder with memory/*.sqlite and episodes.json")
    ap.add_argument("--tasks", action="store_true", help="also print one line per task")
    args = ap.parse_args()
    rows = run_rows(args.run)
    print(f"# {command_line()}")
    if args.tasks:
        for config, split, home, index, kind, holders, of, fired, right in rows:
            print(f"{config} {split} {home} t{index} {kind} {holders}/{of} "
                  f"{'early stop' if fired else '-'} {'right' if right else 'WRONG'}")
    table: dict[tuple, list[int]] = defaultdict(lambda: [0, 0, 0])
    for config, split, _, _, kind, holders, of, fired, right in rows:
        cell = table[(config, split, kind, round(holders / of, 2))]
        cell[0] += 1
        cell[1] += fired
        cell[2] += fired and right
    print("| configuration | split | type | holder share | tasks | early stops | right |")
    print("|---|---|---|---|---|---|---|")
    for (config, split, kind, share), (n, fired, right) in sorted(table.items()):
        print(f"| {config} | {split} | {kind} | {share:.2f} | {n} | {fired} | {right} |")


if __name__ == "__main__":
    main()
