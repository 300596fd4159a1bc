"""`iqa bench` as one call: its options checked and turned into configurations, a dataset and homes; the run
planned (or its stopped part resumed), run over the workers, reported, its memories pictured, and published
if asked.

The options alone describe a run (no environment variable changes it); `SuiteOptions.command_line` writes them
back as the command that reproduces it.
"""

from __future__ import annotations

import os
import platform
import shlex
import time
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from pathlib import Path

from iqa.evaluation import memories
from iqa.evaluation import resume as resumption
from iqa.evaluation.dataset import (
    SPLITS,
    Dataset,
    DatasetError,
    generate_dataset,
    home_scene,
    load_dataset,
    save_dataset,
)
from iqa.evaluation.jobs import JobKey, Pool, remembers, run_jobs_of
from iqa.evaluation.pools import LocalPool
from iqa.evaluation.published import RESULTS_DIR, PublishError, git_commit, publish, results_path
from iqa.evaluation.records import (
    EPISODES_FILE,
    HABITS_CEILING,
    LAMBDAS,
    Config,
    Episode,
    default_configs,
    learned_configs,
    parse_camera,
    parse_detector,
    parse_policy,
    parse_semantic,
    select_configs,
    with_detector,
)
from iqa.evaluation.report import write_episodes, write_outputs
from iqa.evaluation.runner import episode_job, run_bench, select_tasks

SUITES = ("smoke", "default")
Progress = Callable[[str, int, int], None]  # (what runs, episodes done, episodes in all): at the start and as they end


class SuiteError(ValueError):
    """Options that describe no run, or a run that cannot resume or be published; the message names why."""


@dataclass(frozen=True)
class SuiteOptions:
    """What `iqa bench` is asked, as typed (checked by `prepare`); the defaults are the command's."""

    suite: str = "default"
    out: Path = Path("runs/bench")
    dataset: Path | None = None
    seed: int = 0
    tasks_per_home: int | None = None
    homes: str | None = None
    splits: str = "reordered,static"
    workers: int = 2
    memory_mode: str = "thesis"
    perception: str = "oracle"
    only: str | None = None
    lambdas: str | None = None
    policy: str | None = None
    semantic: str | None = None
    detector: str | None = None
    oracle_camera: str = "160x120"
    learned_camera: str = "robot"
    learned_camera_hz: float = 2.5
    resume: bool = False
    ray: str | None = None  # a Ray cluster's address (or "local") to run the jobs on, instead of --workers processes
    ray_token: Path | None = None  # the file of the cluster's token (default: Ray's own places)
    ray_insecure: bool = False  # join a cluster without authentication

    def command_line(self) -> str:
        """The `iqa bench` command line that runs these options again (every option spelled out, whatever the
        defaults; not --resume, which only continues a run, nor --ray, which says where, not what)."""
        args = ["iqa", "bench"]
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("resume", "ray", "ray_token", "ray_insecure") or value is None:
                continue
            text = f"{value:g}" if isinstance(value, float) else str(value)
            args += [f"--{f.name.replace('_', '-')}", text]
        return shlex.join(args)


@dataclass(frozen=True)
class Suite:
    """A checked run: its configurations, the whole dataset (saved beside the results), the dataset with the
    selected tasks, and the splits and homes to run."""

    options: SuiteOptions
    configs: list[Config]
    full: Dataset
    ds: Dataset
    splits: list[str]
    homes: list[str]


@dataclass(frozen=True)
class SuiteRun:
    """What a run left: its tables (tables.md), episodes, seconds over all parts, parts, jobs, the failed ones,
    and the published file (if asked and the run is complete)."""

    out: Path
    tables: str
    episodes: int
    seconds: float
    parts: int
    jobs: int
    failed_jobs: list[str]
    published: Path | None = None


def parse_lambdas(text: str | None) -> tuple[float, ...]:
    """`--lambdas`: numbers in (0, 1], comma-separated (default: the suite's)."""
    if text is None:
        return LAMBDAS
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise SuiteError(f"--lambdas must be numbers separated by commas, got {text!r}") from None
    if not values or any(not 0.0 < v <= 1.0 for v in values):
        raise SuiteError(f"--lambdas must each satisfy 0 < λ ≤ 1, got {text!r}")
    return values


def suite_configs(o: SuiteOptions) -> list[Config]:
    """The configurations the options ask for; SuiteError naming the bad option."""
    if o.memory_mode not in ("thesis", "prior", "none"):
        raise SuiteError(f"--memory-mode must be thesis, prior or none, got {o.memory_mode!r}")
    if o.perception not in ("oracle", "learned", "both"):
        raise SuiteError(f"--perception must be oracle, learned or both, got {o.perception!r}")
    if o.lambdas is not None and o.suite == "smoke":
        raise SuiteError("--lambdas applies to the default suite (the smoke suite runs λ = 1 and 0.5)")
    if o.suite == "smoke":
        configs = [Config(1.0, False, o.memory_mode), Config(0.5, True, o.memory_mode),
                   Config(1.0, False, o.memory_mode, agent="oracle")]
    else:
        configs = default_configs(parse_lambdas(o.lambdas), memory_mode=o.memory_mode)
    if o.perception == "learned":
        configs = [c if c.agent == "oracle" else replace(c, perception="learned") for c in configs]
    elif o.perception == "both":
        configs += learned_configs(o.memory_mode)
    try:
        if o.only is not None:
            kinds = [k.strip() for k in o.only.split(",") if k.strip()]
            if "habits" in kinds:  # the ceiling runs only when asked for
                configs.append(HABITS_CEILING if o.perception != "learned" else
                               replace(HABITS_CEILING, perception="learned"))
            configs = select_configs(configs, kinds)
            if not configs:
                raise SuiteError(f"--only {o.only!r} leaves no configuration (with --perception {o.perception})")
        if o.policy is not None:
            changes = parse_policy(o.policy)
            configs = [c if c.agent == "oracle" else replace(c, policy=changes) for c in configs]
        if o.semantic is not None:
            map_changes = parse_semantic(o.semantic)
            configs = [c if c.agent == "oracle" else replace(c, semantic=map_changes) for c in configs]
        if o.detector is not None:
            detector_changes = parse_detector(o.detector)
            configs = [with_detector(c, detector_changes) for c in configs]
            unread = [k for k, _ in detector_changes if not any(k in dict(c.detector) for c in configs)]
            if unread:
                raise SuiteError(f"--detector {', '.join(unread)}: no configuration's detector reads it (the oracle "
                                 f"detector reads only min_pixels; --perception {o.perception})")
    except SuiteError:
        raise
    except ValueError as exc:
        raise SuiteError(str(exc)) from None
    configs = _with_camera(configs, "oracle", o.oracle_camera, "--oracle-camera")
    configs = _with_camera(configs, "learned", o.learned_camera, "--learned-camera")
    if o.learned_camera_hz > 0:
        configs = [replace(c, camera_hz=o.learned_camera_hz) if c.perception == "learned" else c for c in configs]
    return configs



def _with_camera(configs: list[Config], perception: str, camera: str, option: str) -> list[Config]:
    """The configurations of one perception seeing through a WxH camera ("robot": the sim bridge's)."""
    if camera == "robot":
        return configs
    try:
        parse_camera(camera)
    except ValueError as exc:
        raise SuiteError(f"{option}: {exc}") from None
    return [replace(c, camera=camera) if c.perception == perception else c for c in configs]

def suite_dataset(path: Path | None, suite: str, seed: int) -> Dataset:
    """The dataset file, or the suite's dataset generated from the seed."""
    try:
        if path is not None:
            return load_dataset(path)
        if suite == "smoke":
            return generate_dataset(seed, train_homes=1, test_homes=2, tasks_per_home=4)
        return generate_dataset(seed)
    except (DatasetError, OSError) as exc:
        raise SuiteError(str(exc)) from None


def prepare(o: SuiteOptions) -> Suite:
    """The run the options describe; SuiteError naming the first bad option."""
    if o.suite not in SUITES:
        raise SuiteError(f"--suite must be smoke or default, got {o.suite!r}")
    splits = [sp.strip() for sp in o.splits.split(",") if sp.strip()]
    test_splits = [sp for sp in SPLITS if sp != "train"]
    if not splits or any(sp not in test_splits for sp in splits):
        raise SuiteError(f"--splits must name {' and/or '.join(test_splits)}, got {o.splits!r}")
    configs = suite_configs(o)
    full = suite_dataset(o.dataset, o.suite, o.seed)
    per_home = o.tasks_per_home if o.tasks_per_home is not None else (2 if o.suite == "smoke" else None)
    ds = select_tasks(full, per_home)
    test_homes = [h.name for h in ds.homes if h.split == "test"]
    wanted = test_homes if o.homes is None else [h.strip() for h in o.homes.split(",") if h.strip()]
    unknown = [h for h in wanted if h not in test_homes]
    if unknown or not wanted:
        raise SuiteError(f"--homes: not a test home: {', '.join(unknown) or repr(o.homes)}; there are "
                         f"{', '.join(test_homes)}")
    return Suite(o, configs, full, ds, splits, wanted)


def _resumed(s: Suite, plan: dict) -> tuple[list[dict[str, float]], list[Episode], set[JobKey]]:
    """The stopped run's parts, its episodes and its finished jobs; the unfinished jobs' maps are forgotten."""
    out = s.options.out
    try:
        parts = resumption.load_plan(out, plan)
        earlier = resumption.load_episodes(out)
    except resumption.ResumeError as exc:
        raise SuiteError(str(exc)) from None
    skip = resumption.finished_jobs(out, s.ds, s.configs, s.splits, s.homes, earlier)
    resumption.forget_unfinished(out, [job for job in _jobs(s) if job not in skip])
    return parts, earlier, skip


def _jobs(s: Suite) -> list[JobKey]:
    """Every job of the run."""
    return [j.key for j in run_jobs_of(s.ds, s.splits, s.homes, s.configs)]


def open_pool(o: SuiteOptions) -> Pool:
    """The pool the options name: --workers processes here, or the Ray cluster at --ray; SuiteError if the
    cluster cannot be reached."""
    if o.ray is None:
        return LocalPool(o.workers)
    from iqa.evaluation.cluster import ClusterError, RayPool

    try:
        return RayPool(o.ray, o.workers, o.ray_token, o.ray_insecure)
    except ClusterError as exc:
        raise SuiteError(f"--ray {o.ray}: {exc}") from None


def run_suite(options: SuiteOptions, typed: str, progress: Progress | None = None, publish_as: str | None = None,
              results_dir: Path = RESULTS_DIR) -> SuiteRun:
    """Run the bench the options describe into `options.out` (results.json, episodes.json, tables.md, plots,
    memorial stores and pictures, dataset.json, plan.json), and publish it as `results_dir/NAME.json` if asked
    and every job finished. `typed` is the command as typed (the tables' header). SuiteError on bad options, a
    run that cannot resume, or a name that cannot be published (all before running)."""
    s = prepare(options)
    commit = git_commit()
    if publish_as is not None:
        try:
            results_path(publish_as, results_dir)
        except PublishError as exc:
            raise SuiteError(f"--publish: {exc}") from None
        if commit is None:
            raise SuiteError("--publish: the code is not a git checkout, so the results could name no commit")
    pool = open_pool(options)  # a cluster that takes no jobs fails the run before it writes anything
    try:
        return _run_on(pool, s, typed, progress, publish_as, results_dir, commit)
    finally:
        pool.close()


def _run_on(pool: Pool, s: Suite, typed: str, progress: Progress | None, publish_as: str | None,
            results_dir: Path, commit: str | None) -> SuiteRun:
    """run_suite's run over an open pool."""
    options = s.options
    out = options.out
    out.mkdir(parents=True, exist_ok=True)
    save_dataset(s.full, out / "dataset.json")  # what `iqa replay` runs a task of again
    plan = resumption.plan_of(s.ds, s.configs, s.splits, s.homes)
    parts, earlier, skip = _resumed(s, plan) if options.resume else ([], [], set())
    if not options.resume:
        memories.clear(out)
    memory = {c.name: remembers(c) for c in s.configs}
    kept = sum(1 for e in earlier if episode_job(e, memory) in skip)
    before = sum(float(p.get("seconds", 0.0)) for p in parts)
    started = time.perf_counter()

    def keep(eps: list[Episode]) -> None:
        """Episodes on disk as they come, and this part of the run in the plan."""
        write_episodes(out / EPISODES_FILE, eps)
        resumption.save_plan(out, plan, [*parts, {"episodes": len(eps) - kept,
                                                  "seconds": round(time.perf_counter() - started, 1)}])

    resumption.save_plan(out, plan, parts)
    n_eps = sum(1 for sp in s.splits for t in s.ds.splits[sp] if t.home in s.homes) * len(s.configs)
    jobs = len(_jobs(s))
    what = f"{n_eps} episodes over {len(s.homes)} homes" + (f" ({kept} kept from the stopped run)"
                                                            if options.resume else "")
    if progress:
        progress(what, kept, n_eps)
    run = run_bench(s.ds, s.configs, s.splits, s.homes, pool,
                    (lambda done: progress(what, kept + done, n_eps)) if progress else None, keep,
                    lambda maps: memories.record(out, maps), earlier=earlier, skip=skip, seconds_before=before)
    episodes, wall = run.episodes, run.wall
    parts.append({"episodes": len(episodes) - kept, "seconds": round(wall, 1)})
    resumption.save_plan(out, plan, parts)
    total = before + wall
    meta = {"command": typed, "date": time.strftime("%Y-%m-%d"),
            "machine": f"{platform.machine()}, {os.cpu_count()} cpus", "dataset_seed": s.ds.seed,
            "episodes": len(episodes), "seconds": round(total, 1),
            "episodes_per_second": round(len(episodes) / total, 3) if total > 0 else None,
            "failed_jobs": run.failed_jobs, **({"parts": parts} if len(parts) > 1 else {}),
            **({"ray": options.ray, "ray_auth": "disabled" if options.ray_insecure else "token",
                "placement": run.placement} if options.ray is not None else {}),
            "suite": options.suite, "reproduce": options.command_line(), "commit": commit,
            "date_utc": time.strftime("%Y-%m-%d", time.gmtime())}
    write_outputs(out, run.summaries, episodes, meta)
    memories.pictures(out, {c.name: (c.decay_lambda, c.decay_mode) for c in s.configs},
                      scene_of=lambda home: home_scene(s.ds.home(home)))
    published = None
    if publish_as is not None and not run.failed_jobs:
        try:
            published = publish(out, publish_as, results_dir)
        except (PublishError, OSError) as exc:
            raise SuiteError(f"--publish: {exc}; the run's outputs are in {out} (`iqa results publish {out} "
                             f"{publish_as}` publishes them)") from None
    return SuiteRun(out, (out / "tables.md").read_text(), len(episodes), total, len(parts), jobs, run.failed_jobs,
                    published)
