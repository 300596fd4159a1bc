"""`iqa bench`: the evaluation suite on the fast path (the service cores in one process, lockstep).

Episodes of one home run in order (memory is sequential); homes run in parallel worker processes. The door
approach poses a job searched (a pure function of the home) go to the later jobs of the same home.
"""

from __future__ import annotations

import json
import logging
import statistics
import time
from collections.abc import Callable, Collection, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING

from pydantic import BaseModel, ValidationError

from iqa.evaluation.dataset import Dataset, Task, home_scene, task_arrangement
from iqa.evaluation.memories import TaskMap
from services.planner.approach_store import Entry
from services.planner.settings import PlannerCoreSettings
from services.sim_bridge.settings import CameraSettings, SimBridgeSettings

if TYPE_CHECKING:
    from iqa.evaluation.localstack import LocalStack
    from services.mapping.memory import MemorialMap
    from services.mapping.settings import SemanticSettings
    from services.planner.layout import HomeLayout
    from world.detection import Detector
    from world.scene import Scene

log = logging.getLogger(__name__)
LAMBDAS = (1.0, 0.75, 0.5, 0.25)
EPISODES_FILE = "episodes.json"  # a run's episodes, rewritten as its jobs finish


def parse_camera(text: str) -> tuple[int, int]:
    """ "WxH" as (width, height); ValueError on anything else."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
        CameraSettings(width=width, height=height)
    except (ValueError, ValidationError):
        raise ValueError(f"a camera is WIDTHxHEIGHT (each at least 8), got {text!r}") from None
    return width, height


@dataclass(frozen=True)
class Config:
    """One benchmark configuration (λ = 1 is the memoryless baseline; "oracle" is the floor)."""

    decay_lambda: float
    early_stop: bool
    memory_mode: str = "thesis"
    decay_mode: str = "uniform"
    perception: str = "oracle"
    agent: str = "semantic"
    policy: tuple[tuple[str, str], ...] = ()  # planner policy settings changed from their defaults
    semantic: tuple[tuple[str, str], ...] = ()  # semantic map settings changed from their defaults
    camera: str = ""  # "WxH" of the simulated camera ("": the robot's, as the sim bridge's settings say)
    camera_hz: float | None = None  # frames per second of the simulated camera (None: the sim bridge's)

    @property
    def name(self) -> str:
        """A short label."""
        if self.agent == "oracle":
            return "oracle floor"
        name = f"λ={self.decay_lambda:g} ES={'on' if self.early_stop else 'off'} {self.memory_mode}"
        name = name if self.perception == "oracle" else f"{name} {self.perception}"
        return " ".join([name, *(f"{k}={v}" for k, v in (*self.policy, *self.semantic))])

    def sim_settings(self) -> SimBridgeSettings:
        """The lockstep simulator of this configuration, with its camera."""
        sim = SimBridgeSettings(mode="lockstep")
        changes: dict[str, float] = {} if self.camera_hz is None else {"rate_hz": self.camera_hz}
        if self.camera:
            changes["width"], changes["height"] = parse_camera(self.camera)
        return sim.model_copy(update={"camera": CameraSettings.model_validate({**sim.camera.model_dump(), **changes})})

    def planner_settings(self) -> PlannerCoreSettings:
        """The planner's policy of this configuration: its memory and early stop, and the changed settings."""
        use_memory = self.decay_lambda < 1.0 and self.memory_mode != "none"
        return PlannerCoreSettings.model_validate({**dict(self.policy), "use_memory": use_memory,
                                                   "decay_lambda": self.decay_lambda,
                                                   "early_stop": self.early_stop})

    def semantic_settings(self) -> SemanticSettings:
        """The live semantic map's settings of this configuration (its changed confirmation rules)."""
        from services.mapping.settings import SemanticSettings

        return SemanticSettings.model_validate(dict(self.semantic))


CONFIG_FIELDS = frozenset({"use_memory", "decay_lambda", "early_stop"})  # set by a configuration, not by --policy


def parse_changes(text: str, model: type[BaseModel], what: str, option: str,
                  fixed: frozenset[str] = frozenset()) -> tuple[tuple[str, str], ...]:
    """`name=value,...` changes to a settings model's fields; ValueError naming what is wrong (unknown name,
    a field each configuration sets, a bad value)."""
    pairs = []
    for item in (i.strip() for i in text.split(",")):
        if not item:
            continue
        key, sep, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not key or not value:
            raise ValueError(f"{what} changes are name=value, got {item!r}")
        if key in fixed:
            raise ValueError(f"{key} is set by each configuration (--lambdas, --only), not by {option}")
        if key not in model.model_fields:
            raise ValueError(f"unknown {what} setting {key!r}; known: "
                             f"{', '.join(sorted(set(model.model_fields) - fixed))}")
        pairs.append((key, value))
    try:
        model.model_validate(dict(pairs))
    except ValidationError as exc:
        raise ValueError(f"bad {what}: {exc.errors()[0]['loc'][0]}: {exc.errors()[0]['msg']}") from exc
    return tuple(pairs)


def parse_policy(text: str) -> tuple[tuple[str, str], ...]:
    """`name=value,...` planner policy changes (`iqa bench --policy`)."""
    return parse_changes(text, PlannerCoreSettings, "planner policy", "--policy", CONFIG_FIELDS)


def parse_semantic(text: str) -> tuple[tuple[str, str], ...]:
    """`name=value,...` semantic map changes (`iqa bench --semantic`), e.g. its confirmation rules."""
    from services.mapping.settings import SemanticSettings

    return parse_changes(text, SemanticSettings, "semantic map", "--semantic")


def default_configs(lambdas: Iterable[float] = LAMBDAS, memory_mode: str = "thesis") -> list[Config]:
    """Every λ with and without early stop (once for λ = 1, where early stop never fires) and the oracle."""
    out = []
    for lam in lambdas:
        for es in ((False,) if lam >= 1.0 else (False, True)):
            out.append(Config(lam, es, memory_mode))
    out.append(Config(1.0, False, memory_mode, agent="oracle"))
    return out


def learned_configs(memory_mode: str = "thesis", decay_lambda: float = 0.5) -> list[Config]:
    """The memoryless baseline and one λ with early stop, seen through the learned detector."""
    return [Config(1.0, False, memory_mode, perception="learned"),
            Config(decay_lambda, True, memory_mode, perception="learned")]


CONFIG_KINDS = ("baseline", "memory", "early-stop", "oracle", "learned")


def config_kind(cfg: Config) -> set[str]:
    """What a configuration is: the oracle floor, the memoryless baseline or a memory row (with early stop or
    not), and its perception."""
    kinds = {"oracle"} if cfg.agent == "oracle" else ({"baseline"} if cfg.decay_lambda >= 1.0 else {"memory"})
    if cfg.early_stop and "memory" in kinds:
        kinds.add("early-stop")
    if cfg.perception == "learned":
        kinds.add("learned")
    return kinds


def select_configs(configs: list[Config], kinds: Iterable[str]) -> list[Config]:
    """The configurations of any of the kinds (baseline, memory, early-stop, oracle, learned); ValueError on
    others."""
    wanted = set(kinds)
    unknown = wanted - set(CONFIG_KINDS)
    if unknown:
        raise ValueError(f"unknown configuration kinds {sorted(unknown)}; known: {', '.join(CONFIG_KINDS)}")
    return [c for c in configs if config_kind(c) & wanted]


@cache
def detector_for(perception: str) -> Detector:
    """The detector of a configuration's perception (loaded once per worker process)."""
    from services.perception.detector import make_detector
    from services.perception.settings import PerceptionSettings

    return make_detector(PerceptionSettings(detector=perception))


@dataclass
class Episode:
    """One answered task."""

    config: str
    split: str
    home: str
    index: int
    type: str
    answer: str
    truth: str
    steps: int
    path_length: float
    sim_time: float
    early_stop: bool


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


def config_stack(scene: Scene, layout: HomeLayout, cfg: Config, memory: MemorialMap | None = None) -> LocalStack:
    """The fast path's stack of one configuration in one home, starting from `memory` (default: an empty one if
    the configuration has memory)."""
    from iqa.evaluation.localstack import LocalStack
    from services.mapping.memory import MemorialMap
    from services.mapping.settings import MappingSettings, MemorySettings

    mapping = MappingSettings(semantic=cfg.semantic_settings(),
                              memory=MemorySettings(mode=cfg.memory_mode, decay_lambda=cfg.decay_lambda,
                                                    decay_mode=cfg.decay_mode))
    stack = LocalStack(scene, cfg.sim_settings(), mapping_settings=mapping, layout=layout,
                       detector=detector_for(cfg.perception))
    if memory is None and cfg.planner_settings().use_memory:
        memory = MemorialMap.empty(stack.mapping.semantic.probs.shape, cfg.decay_lambda, cfg.decay_mode)
    stack.use_memory(memory)
    return stack


def run_task(ds: Dataset, split: str, task: Task, cfg: Config, stack: LocalStack) -> tuple[Episode, TaskMap]:
    """One task on a configuration's stack: its episode, and the task map the memory folded in."""
    from services.planner.episode import EpisodeRunner
    from services.planner.oracle import OracleRunner
    from services.planner.question import parse_question

    arrangement = task_arrangement(ds, split, task, stack.scene)
    stack.load(arrangement)
    question = parse_question(task.question)
    runner = (OracleRunner if cfg.agent == "oracle" else EpisodeRunner)(stack.layout, stack, cfg.planner_settings())
    if cfg.agent == "oracle":
        runner.arrangement = arrangement
    r = runner.run(question, task.question, f"{task.home}-{task.index}")
    probs, coverage = stack.finish()
    episode = Episode(cfg.name, split, task.home, task.index, task.type, r.answer, task.answer, r.steps,
                      r.path_length, r.sim_time, r.early_stop)
    return episode, TaskMap(cfg.name, split, task.home, task.index, task.question, question.object, probs, coverage,
                            stack.mapping.semantic.spec, asdict(cfg), list(r.visited))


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
class Summary:
    """One configuration's record in results.json."""

    config: str
    split: str
    decay_lambda: float
    early_stop: bool
    memory_mode: str
    perception: str
    camera: str
    episodes: int
    accuracy: float
    accuracy_by_type: dict[str, float]
    mean_steps: float
    median_steps: float
    mean_path_length: float
    early_stop_rate: float
    early_stop_accuracy: float | None
    seconds: float = 0.0
    extra: dict = field(default_factory=dict)


def summarise(cfg: Config, split: str, eps: list[Episode], seconds: float) -> Summary:
    """Accuracy per type and overall, episode lengths, early-stop activation and its accuracy."""
    def acc(items: list[Episode]) -> float:
        return round(sum(e.answer == e.truth for e in items) / len(items), 4) if items else float("nan")

    fired = [e for e in eps if e.early_stop]
    by_type = {t: acc([e for e in eps if e.type == t]) for t in ("existence", "counting", "contains")}
    steps = [e.steps for e in eps]
    camera = "{width}x{height} at {rate_hz:g} Hz".format(**cfg.sim_settings().camera.model_dump())
    return Summary(cfg.name, split, cfg.decay_lambda, cfg.early_stop, cfg.memory_mode, cfg.perception, camera,
                   len(eps),
                   acc(eps), by_type, round(statistics.fmean(steps), 2), float(statistics.median(steps)),
                   round(statistics.fmean(e.path_length for e in eps), 3), round(len(fired) / len(eps), 4),
                   acc(fired) if fired else None, round(seconds, 1))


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


def write_episodes(path: Path, episodes: list[Episode]) -> None:
    """Episodes as JSON, replaced atomically (a killed run leaves the last complete file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps([asdict(e) for e in episodes]))
    tmp.replace(path)


def write_outputs(out: Path, summaries: list[Summary], episodes: list[Episode], meta: dict) -> None:
    """results.json, episodes.json and tables.md under `out`, plus the plots."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps({"meta": meta, "configurations": [asdict(s) for s in summaries]},
                                                 indent=2))
    write_episodes(out / EPISODES_FILE, episodes)
    (out / "tables.md").write_text(tables(summaries, meta) + breakdown(summaries, episodes))
    plot(out, summaries)


def tables(summaries: list[Summary], meta: dict) -> str:
    """Markdown tables shaped like the thesis's Tables 5-2 to 5-5 (one per split)."""
    lines = [f"# Benchmark results\n\n{meta.get('command', '')}\n"]
    for split in dict.fromkeys(s.split for s in summaries):
        lines += [f"\n## {split} split\n",
                  "| configuration | existence | counting | contains | overall | mean steps | median steps | "
                  "path (m) | early stop rate | accuracy when fired | episodes |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        for s in (x for x in summaries if x.split == split):
            a = s.accuracy_by_type
            fired = "–" if s.early_stop_accuracy is None else f"{s.early_stop_accuracy:.3f}"
            lines.append(f"| {s.config} | {a['existence']:.3f} | {a['counting']:.3f} | {a['contains']:.3f} | "
                         f"{s.accuracy:.3f} | {s.mean_steps:.1f} | {s.median_steps:.0f} | {s.mean_path_length:.2f} | "
                         f"{s.early_stop_rate:.2f} | {fired} | {s.episodes} |")
    return "\n".join(lines) + "\n"


def baselines_of(summaries: list[Summary]) -> dict[tuple[str, str], str]:
    """(split, memory configuration) -> the memoryless baseline seen through the same perception."""
    out = {}
    for s in summaries:
        if s.config == "oracle floor" or s.decay_lambda >= 1.0:
            continue
        base = next((b.config for b in summaries if b.split == s.split and b.perception == s.perception
                     and b.decay_lambda >= 1.0 and b.config != "oracle floor"), None)
        if base is not None:
            out[s.split, s.config] = base
    return out


def breakdown(summaries: list[Summary], episodes: list[Episode]) -> str:
    """Markdown: each memory configuration's steps against its baseline by task position and by question type
    and answer (`iqa.evaluation.breakdown`), and the wrong answers."""
    from iqa.evaluation.breakdown import breakdown_tables

    first = PlannerCoreSettings().early_stop_min_tasks
    return "\n## Steps against the baseline, by task position and by question\n" + \
        breakdown_tables(episodes, baselines_of(summaries), first)


def plot(out: Path, summaries: list[Summary]) -> None:
    """Accuracy and mean episode length against λ, with and without early stop, per split."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for split in dict.fromkeys(s.split for s in summaries):
        for es in (False, True):
            rows = sorted((s for s in summaries if s.split == split and "oracle" not in s.config
                           and (s.early_stop == es or s.decay_lambda >= 1.0)), key=lambda s: s.decay_lambda)
            if not rows:
                continue
            lam = [s.decay_lambda for s in rows]
            label = f"{split}, early stop {'on' if es else 'off'}"
            axes[0].plot(lam, [s.accuracy for s in rows], marker="o", label=label)
            axes[1].plot(lam, [s.mean_steps for s in rows], marker="o", label=label)
    for ax, title in zip(axes, ("accuracy", "mean episode length (steps)"), strict=True):
        ax.set_xlabel("λ (1 = no memory)")
        ax.set_title(title)
        ax.invert_xaxis()
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "accuracy_steps_vs_lambda.png", dpi=110)
    plt.close(fig)


def select_tasks(ds: Dataset, tasks_per_home: int | None) -> Dataset:
    """A dataset whose test splits keep the first `tasks_per_home` tasks of each home."""
    if tasks_per_home is None:
        return ds
    splits = {k: tuple(t for t in v if t.index < tasks_per_home) for k, v in ds.splits.items()}
    return ds.model_copy(update={"splits": splits})


def tasks_of(ds: Dataset, split: str) -> list[Task]:
    """A split's tasks."""
    return list(ds.splits[split])
