"""Running the bench: each (split, home, configuration) job on the fast path (the service cores in one process,
lockstep), over a pool of workers (`iqa.evaluation.pools`: processes here, or a Ray cluster).

Episodes of one job run in order (memory is sequential); jobs run in parallel. The door approach poses a job
searched (a pure function of the home) go to the later jobs of the same home.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Collection, Iterable
from dataclasses import asdict, dataclass, field
from functools import cache
from typing import TYPE_CHECKING

from iqa.evaluation.dataset import Dataset, Task, home_scene, task_arrangement
from iqa.evaluation.jobs import ApproachCache, HomeJob, Job, JobKey, JobLost, Pool, PoolLost, remembers, run_jobs_of
from iqa.evaluation.memories import TaskMap
from iqa.evaluation.records import Config, Episode, Summary, detector_settings
from iqa.evaluation.report import summarise

if TYPE_CHECKING:
    from iqa.evaluation.localstack import LocalStack
    from services.mapping.memory import MemorialMap
    from services.mapping.places import PlaceEvidence
    from services.planner.layout import HomeLayout
    from world.detection import Detector
    from world.scene import Scene

POLL_SECONDS = 0.5  # how often the runner looks for finished episodes while jobs run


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
             approach: ApproachCache | None = None,
             on_episode: Callable[[Episode], None] | None = None, task: int | None = None) -> HomeJob:
    """Every configuration's episodes of one home's tasks in order (or of its task of index `task` only),
    starting from door approach poses already searched in this home, and returning them all with the memory
    configurations' task maps; `on_episode` hears of each episode as it ends."""
    from services.planner.layout import HomeLayout

    logging.getLogger("services").setLevel(logging.ERROR)
    scene = home_scene(ds.home(home))
    tasks = [t for t in ds.splits[split] if t.home == home and (task is None or t.index == task)]
    out: list[Episode] = []
    maps: list[TaskMap] = []
    layout = HomeLayout(scene)
    layout.seed_approach(approach or {})
    for cfg in configs:
        stack = config_stack(scene, layout, cfg)
        for task in tasks:
            episode, task_map = run_task(ds, split, task, cfg, stack)
            out.append(episode)
            if on_episode is not None:
                on_episode(episode)
            if remembers(cfg):
                maps.append(task_map)
    return HomeJob(out, layout.approach_cache(), maps)


@dataclass
class BenchRun:
    """What a bench run produced: summaries, episodes (in the run's order), wall seconds, the jobs that died
    (with why) and where each finished job ran."""

    summaries: list[Summary]
    episodes: list[Episode]
    wall: float
    failed_jobs: list[str]
    placement: dict[str, str] = field(default_factory=dict)


def run_jobs(ds: Dataset, jobs: list[Job], pool: Pool, on_job: Callable[[Job, HomeJob], None],
             on_progress: Callable[[int], None] | None = None) -> list[str]:
    """Run the jobs over the pool, as many at a time as it has slots, in order; `on_job` gets each finished
    job's result, `on_progress` the episodes ended so far after each one. A job that raises, or whose worker or
    node dies, loses only its own episodes; the failed jobs' labels with why are returned."""
    queue = list(jobs)
    running: dict[object, Job] = {}
    approach: dict[str, ApproachCache] = {}
    reported: dict[JobKey, int] = {}  # episodes the running jobs said they ended
    counted: dict[JobKey, int] = {}  # episodes of the finished jobs
    failed: list[str] = []

    def fill() -> None:
        while queue and len(running) < pool.slots():
            job = queue.pop(0)
            running[pool.submit(job, ds, dict(approach.get(job.home, {})))] = job

    fill()
    while running:
        done = pool.wait(list(running), POLL_SECONDS)
        news = pool.progress()
        for key in news:
            reported[key] = reported.get(key, 0) + 1
        for handle in done:
            job = running.pop(handle)
            try:
                result = pool.result(handle)
            except PoolLost as exc:  # the pool takes no more jobs: this one and every other is lost
                failed += [f"{j.label}: {exc}" for j in [job, *running.values(), *queue]]
                running.clear()
                queue.clear()
                break
            except JobLost as exc:
                failed.append(f"{job.label}: {exc}")
                continue
            counted[job.key] = len(result.episodes)
            approach.setdefault(job.home, {}).update(result.approach)
            on_job(job, result)
        if on_progress and (news or done):
            on_progress(sum(counted.values()) + sum(n for k, n in reported.items() if k not in counted))
        fill()
    return failed


def run_bench(ds: Dataset, configs: list[Config], splits: Iterable[str], homes: list[str], pool: Pool,
              on_progress: Callable[[int], None] | None = None,
              on_episodes: Callable[[list[Episode]], None] | None = None,
              on_maps: Callable[[list[TaskMap]], None] | None = None,
              earlier: Iterable[Episode] = (), skip: Collection[JobKey] = (),
              seconds_before: float = 0.0) -> BenchRun:
    """Run every (split, home, configuration) job over the pool (`iqa.evaluation.pools.LocalPool(n)`: n worker
    processes here; the caller closes it). A job
    that raises (or whose worker dies) loses only its own episodes; `on_progress` hears the episodes ended in
    this run as they end, `on_episodes` gets all episodes so far after each job (to keep them on disk as they
    come), `on_maps` each job's task maps of its memory configuration. A resumed run skips the jobs in `skip`,
    whose episodes are in `earlier` (they took `seconds_before`)."""
    splits = list(splits)
    jobs = [j for j in run_jobs_of(ds, splits, homes, configs) if j.key not in skip]
    t0 = time.perf_counter()
    memory = {c.name: remembers(c) for c in configs}
    episodes: list[Episode] = [e for e in earlier if episode_job(e, memory) in skip]
    placement: dict[str, str] = {}

    def finished(job: Job, result: HomeJob) -> None:
        episodes.extend(result.episodes)
        if result.node:
            placement[job.label] = result.node
        if on_maps and result.maps:
            on_maps(result.maps)
        if on_episodes:
            on_episodes(in_order(episodes, splits, configs))

    failed = run_jobs(ds, jobs, pool, finished, on_progress) if jobs else []
    wall = time.perf_counter() - t0
    summaries = []
    for split in splits:
        for cfg in configs:
            eps = [e for e in episodes if e.split == split and e.config == cfg.name]
            if eps:
                summaries.append(summarise(cfg, split, eps, wall + seconds_before))
    return BenchRun(summaries, in_order(episodes, splits, configs), wall, failed, placement)


def episode_job(e: Episode, memory: dict[str, bool]) -> JobKey:
    """The key of the job an episode came from, given which configurations remember."""
    return (e.split, e.home, e.config, None if memory.get(e.config, True) else e.index)


def in_order(episodes: Iterable[Episode], splits: list[str], configs: list[Config]) -> list[Episode]:
    """Episodes in the run's order (split, configuration, home, task), whatever order the jobs ended in: the same
    run gives the same episodes file on any pool."""
    split_rank = {s: i for i, s in enumerate(splits)}
    config_rank = {c.name: i for i, c in enumerate(configs)}
    return sorted(episodes, key=lambda e: (split_rank.get(e.split, len(split_rank)),
                                           config_rank.get(e.config, len(config_rank)), e.home, e.index))


def select_tasks(ds: Dataset, tasks_per_home: int | None) -> Dataset:
    """A dataset whose test splits keep the first `tasks_per_home` tasks of each home."""
    if tasks_per_home is None:
        return ds
    splits = {k: tuple(t for t in v if t.index < tasks_per_home) for k, v in ds.splits.items()}
    return ds.model_copy(update={"splits": splits})


def tasks_of(ds: Dataset, split: str) -> list[Task]:
    """A split's tasks."""
    return list(ds.splits[split])
