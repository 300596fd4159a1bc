"""Running the bench: each (split, home) job on the fast path (the service cores in one process, lockstep), over
a pool of worker processes.

Episodes of one home run in order (memory is sequential); homes run in parallel worker processes. The door
approach poses a job searched (a pure function of the home) go to the later jobs of the same home.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Collection, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field
from functools import cache
from typing import TYPE_CHECKING

from iqa.evaluation.dataset import Dataset, Task, home_scene, task_arrangement
from iqa.evaluation.memories import TaskMap
from iqa.evaluation.records import Config, Episode, Summary, detector_settings
from iqa.evaluation.report import summarise
from services.planner.approach_store import Entry

if TYPE_CHECKING:
    from iqa.evaluation.localstack import LocalStack
    from services.mapping.memory import MemorialMap
    from services.mapping.places import PlaceEvidence
    from services.planner.layout import HomeLayout
    from world.detection import Detector
    from world.scene import Scene

ApproachCache = dict[str, Entry]  # see HomeLayout.approach_cache


@dataclass
class HomeJob:
    """What one (split, home) job produced: its episodes, the door approach poses searched in the home, and
    the task maps its memory configurations folded in."""

    episodes: list[Episode]
    approach: ApproachCache
    maps: list[TaskMap] = field(default_factory=list)


def run_home(ds: Dataset, split: str, home: str, configs: list[Config],
             approach: ApproachCache | None = None) -> list[Episode]:
    """Every configuration's episodes of one home, tasks in order (a worker's job)."""
    return home_job(ds, split, home, configs, approach).episodes


@cache
def detector_for(perception: str, changes: tuple[tuple[str, str], ...] = ()) -> Detector:
    """The detector of a configuration's perception with its changed settings (loaded once per worker process)."""
    from services.perception.detector import make_detector

    return make_detector(detector_settings(perception, changes))


def home_evidence(scene: Scene, cfg: Config, found: Iterable[dict[str, list[int]] | None] = ()) -> PlaceEvidence:
    """A home's place evidence after its finished tasks' records of where they looked and what they found (none:
    empty), forgetting at the configuration's `place_decay`."""
    from services.mapping.places import evidence_of
    from world.vocabulary import CLASS_NAMES

    return evidence_of(tuple(r.name for r in scene.receptacles), len(CLASS_NAMES),
                       cfg.planner_settings().place_decay, found)


def config_stack(scene: Scene, layout: HomeLayout, cfg: Config, memory: MemorialMap | None = None,
                 evidence: PlaceEvidence | None = None) -> LocalStack:
    """The fast path's stack of one configuration in one home, starting from `memory` and its place `evidence`
    (default: empty ones if the configuration has memory)."""
    from iqa.evaluation.localstack import LocalStack
    from services.mapping.memory import MemorialMap

    stack = LocalStack(scene, cfg.sim_settings(), mapping_settings=cfg.mapping_settings(), layout=layout,
                       detector=detector_for(cfg.perception, cfg.detector))
    if memory is None and cfg.planner_settings().use_memory:
        memory = MemorialMap.empty(stack.mapping.semantic.probs.shape, cfg.decay_lambda, cfg.decay_mode)
    if memory is not None and evidence is None:
        evidence = home_evidence(scene, cfg)
    stack.use_memory(memory, evidence)
    return stack


def run_task(ds: Dataset, split: str, task: Task, cfg: Config, stack: LocalStack) -> tuple[Episode, TaskMap]:
    """One task on a configuration's stack: its episode, and the task map the memory folded in."""
    from iqa.evaluation.dataset import split_habits
    from iqa.evaluation.truth import habit_presence
    from services.planner.episode import EpisodeRunner
    from services.planner.oracle import HabitsRunner, OracleRunner
    from services.planner.question import parse_question

    arrangement = task_arrangement(ds, split, task, stack.scene)
    stack.load(arrangement)
    question = parse_question(task.question)
    agent = {"oracle": OracleRunner, "habits": HabitsRunner}.get(cfg.agent, EpisodeRunner)
    runner = agent(stack.layout, stack, cfg.planner_settings())
    if isinstance(runner, OracleRunner):
        runner.arrangement = arrangement
    elif isinstance(runner, HabitsRunner):
        runner.presence = habit_presence(stack.scene, split_habits(stack.scene, split, ds.firmness))
    r = runner.run(question, task.question, f"{task.home}-{task.index}")
    found = stack.found_in(r.looked)
    probs, coverage = stack.finish(found)
    episode = Episode(cfg.name, split, task.home, task.index, task.type, r.answer, task.answer, r.steps,
                      r.path_length, r.sim_time, r.early_stop)
    return episode, TaskMap(cfg.name, split, task.home, task.index, task.question, question.object, probs, coverage,
                            stack.mapping.semantic.spec, asdict(cfg), list(r.visited), found)


def home_job(ds: Dataset, split: str, home: str, configs: list[Config],
             approach: ApproachCache | None = None) -> HomeJob:
    """run_home, starting from door approach poses already searched in this home, and returning them all with
    the memory configurations' task maps."""
    from services.planner.layout import HomeLayout

    logging.getLogger("services").setLevel(logging.ERROR)
    scene = home_scene(ds.home(home))
    tasks = [t for t in ds.splits[split] if t.home == home]
    out: list[Episode] = []
    maps: list[TaskMap] = []
    layout = HomeLayout(scene)
    layout.seed_approach(approach or {})
    for cfg in configs:
        stack = config_stack(scene, layout, cfg)
        for task in tasks:
            episode, task_map = run_task(ds, split, task, cfg, stack)
            out.append(episode)
            if stack.memory is not None and cfg.agent != "oracle":
                maps.append(task_map)
    return HomeJob(out, layout.approach_cache(), maps)


@dataclass
class BenchRun:
    """What a bench run produced: summaries, episodes, wall seconds and the jobs that died (with why)."""

    summaries: list[Summary]
    episodes: list[Episode]
    wall: float
    failed_jobs: list[str]


def run_bench(ds: Dataset, configs: list[Config], splits: Iterable[str], homes: list[str], workers: int,
              on_done: Callable[[int, int], None] | None = None,
              on_episodes: Callable[[list[Episode]], None] | None = None,
              on_maps: Callable[[list[TaskMap]], None] | None = None,
              earlier: Iterable[Episode] = (), skip: Collection[tuple[str, str]] = (),
              seconds_before: float = 0.0) -> BenchRun:
    """Run every (split, home) job over the workers. A job that raises (or whose worker dies) loses only its own
    episodes; `on_episodes` gets all episodes so far after each job (to keep them on disk as they come), `on_maps`
    each job's task maps of its memory configurations. A resumed run skips the jobs in `skip`, whose episodes
    are in `earlier` (they took `seconds_before`)."""
    splits = list(splits)
    jobs = [(split, home) for split in splits for home in homes if (split, home) not in skip]
    t0 = time.perf_counter()
    episodes: list[Episode] = [e for e in earlier if (e.split, e.home) in skip]
    failed: list[str] = []
    approach: dict[str, ApproachCache] = {home: {} for home in homes}
    with ProcessPoolExecutor(max_workers=workers) as pool:
        queue = list(jobs)
        running: dict[Future, tuple[str, str]] = {}

        def submit() -> None:
            split, home = queue.pop(0)
            running[pool.submit(home_job, ds, split, home, configs, dict(approach[home]))] = (split, home)

        for _ in range(min(workers, len(queue))):
            submit()
        finished = 0
        while running:
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in done:
                split, home = running.pop(fut)
                try:
                    job = fut.result()
                    eps, cache = job.episodes, job.approach
                except BrokenProcessPool as exc:  # a worker died: the pool takes no more jobs
                    failed += [f"{sp} {h}: {exc}" for sp, h in [(split, home), *running.values(), *queue]]
                    running.clear()
                    queue.clear()
                    break
                except Exception as exc:  # any error in one home's job must not end the others
                    failed.append(f"{split} {home}: {type(exc).__name__}: {exc}")
                    eps, cache, job = [], {}, None
                episodes.extend(eps)
                if on_maps and job is not None and job.maps:
                    on_maps(job.maps)
                approach[home].update(cache)
                finished += 1
                if on_done:
                    on_done(finished, len(jobs))
                if on_episodes:
                    on_episodes(episodes)
                if queue:
                    submit()
    wall = time.perf_counter() - t0
    summaries = []
    for split in splits:
        for cfg in configs:
            eps = [e for e in episodes if e.split == split and e.config == cfg.name]
            if eps:
                summaries.append(summarise(cfg, split, eps, wall + seconds_before))
    return BenchRun(summaries, episodes, wall, failed)


def select_tasks(ds: Dataset, tasks_per_home: int | None) -> Dataset:
    """A dataset whose test splits keep the first `tasks_per_home` tasks of each home."""
    if tasks_per_home is None:
        return ds
    splits = {k: tuple(t for t in v if t.index < tasks_per_home) for k, v in ds.splits.items()}
    return ds.model_copy(update={"splits": splits})


def tasks_of(ds: Dataset, split: str) -> list[Task]:
    """A split's tasks."""
    return list(ds.splits[split])
