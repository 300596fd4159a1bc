"""`iqa bench` and `iqa replay`: the evaluation suite on the fast path, and one of its tasks run again."""

from __future__ import annotations

import json
from dataclasses import asdict, replace
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from iqa.exits import fail

if TYPE_CHECKING:
    from iqa.evaluation.bench import Config, Episode
    from iqa.evaluation.dataset import Dataset


def bench(
    suite: Annotated[str, typer.Option(help="smoke (2 homes, 2 tasks each) or default (5 test homes)")] = "default",
    out: Annotated[Path, typer.Option(help="folder for results.json, tables.md and plots")] = Path("runs/bench"),
    dataset: Annotated[Path | None, typer.Option(help="a dataset file (default: generated from --seed)")] = None,
    seed: Annotated[int, typer.Option(help="dataset seed")] = 0,
    tasks_per_home: Annotated[int | None, typer.Option(help="first N tasks of each test home")] = None,
    homes: Annotated[str | None, typer.Option(help="only these test homes, comma-separated (default: all)")
                     ] = None,
    splits: Annotated[str, typer.Option(help="the evaluation splits to run, comma-separated")] = "reordered,static",
    workers: Annotated[int, typer.Option(min=1, help="worker processes (homes run in parallel)")] = 2,
    memory_mode: Annotated[str, typer.Option(help="thesis, prior or none")] = "thesis",
    perception: Annotated[str, typer.Option(help="oracle, learned (every configuration), or both (the oracle's "
                                                 "configurations plus the learned detector's baseline and λ=0.5 "
                                                 "with early stop)")] = "oracle",
    only: Annotated[str | None, typer.Option(help="run only these kinds of configuration, comma-separated: "
                                                  "baseline, memory, early-stop (the memory rows with early "
                                                  "stop), oracle, learned")] = None,
    lambdas: Annotated[str | None, typer.Option(help="the default suite's λ values, comma-separated "
                                                     "(default: 1, 0.75, 0.5, 0.25)")] = None,
    policy: Annotated[str | None, typer.Option(help="planner policy settings changed for every configuration, "
                                                    "name=value comma-separated (e.g. early_stop_counting=false)")
                      ] = None,
    semantic: Annotated[str | None, typer.Option(help="semantic map settings changed for every configuration, "
                                                      "name=value comma-separated (e.g. min_detection_rate=0.6)")
                        ] = None,
    oracle_camera: Annotated[str, typer.Option(help="camera WxH of the configurations that see through the "
                                                    "oracle (its pixel rules are set for 160x120 and scale); "
                                                    "'robot': the sim bridge's camera")] = "160x120",
    learned_camera_hz: Annotated[float, typer.Option(min=0.0, help="frames per second of the camera of the "
                                                     "configurations that see through the learned detector (2.5 "
                                                     "answers as the robot's 5: docs/results.md); 0: the sim "
                                                     "bridge's rate")] = 2.5,
    resume: Annotated[bool, typer.Option(help="continue the stopped run in --out (same options and code): its "
                                              "finished (split, home) jobs are kept, the others run again")
                      ] = False,
) -> None:
    """Run the evaluation suite on the fast path: accuracy and episode length per configuration."""
    import platform
    import sys
    import time as _time

    from rich.progress import Progress

    from iqa.evaluation import memories
    from iqa.evaluation import resume as resumption
    from iqa.evaluation.bench import EPISODES_FILE, run_bench, select_tasks, write_episodes, write_outputs
    from iqa.evaluation.dataset import SPLITS, save_dataset

    if suite not in ("smoke", "default"):
        fail(f"--suite must be smoke or default, got {suite!r}")
    run_splits = [sp.strip() for sp in splits.split(",") if sp.strip()]
    test_splits = [sp for sp in SPLITS if sp != "train"]
    if not run_splits or any(sp not in test_splits for sp in run_splits):
        fail(f"--splits must name {' and/or '.join(test_splits)}, got {splits!r}")
    configs = _configs(suite, memory_mode, perception, only, lambdas, policy, semantic, oracle_camera,
                       learned_camera_hz)
    full = _dataset(dataset, suite, seed)
    per_home = tasks_per_home if tasks_per_home is not None else (2 if suite == "smoke" else None)
    ds = select_tasks(full, per_home)
    test_homes = [h.name for h in ds.homes if h.split == "test"]
    wanted = test_homes if homes is None else [h.strip() for h in homes.split(",") if h.strip()]
    unknown = [h for h in wanted if h not in test_homes]
    if unknown or not wanted:
        fail(f"--homes: not a test home: {', '.join(unknown) or repr(homes)}; there are {', '.join(test_homes)}")
    out.mkdir(parents=True, exist_ok=True)
    save_dataset(full, out / "dataset.json")  # what `iqa replay` runs a task of again
    plan = resumption.plan_of(ds, configs, run_splits, wanted)
    parts, earlier, skip = _resumed(out, plan, ds, configs, run_splits, wanted) if resume else ([], [], set())
    if not resume:
        memories.clear(out)
    kept = sum(1 for e in earlier if (e.split, e.home) in skip)
    before = sum(float(p.get("seconds", 0.0)) for p in parts)
    started = _time.perf_counter()

    def keep(eps: list) -> None:
        """Episodes on disk as they come, and this part of the run in the plan."""
        write_episodes(out / EPISODES_FILE, eps)
        resumption.save_plan(out, plan, [*parts, {"episodes": len(eps) - kept,
                                                  "seconds": round(_time.perf_counter() - started, 1)}])

    resumption.save_plan(out, plan, parts)
    n_eps = sum(1 for sp in run_splits for t in ds.splits[sp] if t.home in wanted) * len(configs)
    with Progress() as progress:
        job = progress.add_task(f"{n_eps} episodes over {len(wanted)} homes"
                                + (f" ({kept} kept from the stopped run)" if resume else ""),
                                total=len(wanted) * len(run_splits), completed=len(skip))
        run = run_bench(ds, configs, run_splits, wanted, workers,
                        lambda i, n: progress.update(job, completed=len(skip) + i), keep,
                        lambda maps: memories.record(out, maps), earlier=earlier, skip=skip, seconds_before=before)
    episodes, wall = run.episodes, run.wall
    parts.append({"episodes": len(episodes) - kept, "seconds": round(wall, 1)})
    resumption.save_plan(out, plan, parts)
    total = before + wall
    meta = {"command": "iqa " + " ".join(sys.argv[1:]), "date": _time.strftime("%Y-%m-%d"),
            "machine": f"{platform.machine()}, {__import__('os').cpu_count()} cpus", "dataset_seed": ds.seed,
            "episodes": len(episodes), "seconds": round(total, 1),
            "episodes_per_second": round(len(episodes) / total, 3) if total > 0 else None,
            "failed_jobs": run.failed_jobs, **({"parts": parts} if len(parts) > 1 else {})}
    write_outputs(out, run.summaries, episodes, meta)
    memories.pictures(out, {c.name: (c.decay_lambda, c.decay_mode) for c in configs})
    typer.echo((out / "tables.md").read_text())
    typer.echo(f"{len(episodes)} episodes in {total:.0f} s ({len(episodes) / max(total, 1e-9):.2f} per second"
               + (f", {len(parts)} parts" if len(parts) > 1 else "") + f"); outputs in {out}")
    if run.failed_jobs:
        fail(f"{len(run.failed_jobs)} of {len(wanted) * len(run_splits)} jobs failed (their homes' episodes are "
             "missing from the results):\n  " + "\n  ".join(run.failed_jobs))


def _dataset(path: Path | None, suite: str, seed: int) -> Dataset:
    """The dataset file, or the suite's dataset generated from the seed."""
    from iqa.evaluation.dataset import DatasetError, generate_dataset, load_dataset

    try:
        if path is not None:
            return load_dataset(path)
        if suite == "smoke":
            return generate_dataset(seed, train_homes=1, test_homes=2, tasks_per_home=4)
        return generate_dataset(seed)
    except (DatasetError, OSError) as exc:
        fail(str(exc))


def _lambdas(text: str | None) -> tuple[float, ...]:
    """`--lambdas`: numbers in (0, 1], comma-separated (default: the suite's)."""
    from iqa.evaluation.bench import LAMBDAS

    if text is None:
        return LAMBDAS
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        fail(f"--lambdas must be numbers separated by commas, got {text!r}")
    if not values or any(not 0.0 < v <= 1.0 for v in values):
        fail(f"--lambdas must each satisfy 0 < λ ≤ 1, got {text!r}")
    return values


def _configs(suite: str, memory_mode: str, perception: str, only: str | None, lambdas: str | None,
             policy: str | None, semantic: str | None, oracle_camera: str, learned_camera_hz: float
             ) -> list[Config]:
    """The configurations the options ask for; exits naming the bad option."""
    from iqa.evaluation.bench import (
        Config,
        default_configs,
        learned_configs,
        parse_camera,
        parse_policy,
        parse_semantic,
        select_configs,
    )

    if memory_mode not in ("thesis", "prior", "none"):
        fail(f"--memory-mode must be thesis, prior or none, got {memory_mode!r}")
    if perception not in ("oracle", "learned", "both"):
        fail(f"--perception must be oracle, learned or both, got {perception!r}")
    if lambdas is not None and suite == "smoke":
        fail("--lambdas applies to the default suite (the smoke suite runs λ = 1 and 0.5)")
    if suite == "smoke":
        configs = [Config(1.0, False, memory_mode), Config(0.5, True, memory_mode),
                   Config(1.0, False, memory_mode, agent="oracle")]
    else:
        configs = default_configs(_lambdas(lambdas), memory_mode=memory_mode)
    if perception == "learned":
        configs = [c if c.agent == "oracle" else replace(c, perception="learned") for c in configs]
    elif perception == "both":
        configs += learned_configs(memory_mode)
    try:
        if only is not None:
            configs = select_configs(configs, [k.strip() for k in only.split(",") if k.strip()])
            if not configs:
                fail(f"--only {only!r} leaves no configuration (with --perception {perception})")
        if policy is not None:
            changes = parse_policy(policy)
            configs = [c if c.agent == "oracle" else replace(c, policy=changes) for c in configs]
        if semantic is not None:
            map_changes = parse_semantic(semantic)
            configs = [c if c.agent == "oracle" else replace(c, semantic=map_changes) for c in configs]
    except ValueError as exc:
        fail(str(exc))
    if oracle_camera != "robot":
        try:
            parse_camera(oracle_camera)
        except ValueError as exc:
            fail(f"--oracle-camera: {exc}")
        configs = [replace(c, camera=oracle_camera) if c.perception == "oracle" else c for c in configs]
    if learned_camera_hz > 0:
        configs = [replace(c, camera_hz=learned_camera_hz) if c.perception == "learned" else c for c in configs]
    return configs


def _resumed(out: Path, plan: dict, ds: Dataset, configs: list[Config], splits: list[str], homes: list[str]
             ) -> tuple[list[dict[str, float]], list[Episode], set[tuple[str, str]]]:
    """The stopped run's parts, its episodes and its finished jobs; the unfinished jobs' maps are forgotten."""
    from iqa.evaluation import resume as resumption

    try:
        parts = resumption.load_plan(out, plan)
        earlier = resumption.load_episodes(out)
    except resumption.ResumeError as exc:
        fail(str(exc))
    skip = resumption.finished_jobs(out, ds, configs, splits, homes, earlier)
    resumption.forget_unfinished(out, configs, [(sp, h) for sp in splits for h in homes if (sp, h) not in skip])
    return parts, earlier, skip


def replay(
    run: Annotated[Path, typer.Argument(help="an iqa bench output folder (with memory/*.sqlite)")],
    split: Annotated[str, typer.Option(help="reordered or static")] = "reordered",
    home: Annotated[str, typer.Option(help="a test home, e.g. home_025")] = "home_025",
    task: Annotated[int, typer.Option(min=0, help="the task's index in the home's sequence")] = 0,
    config: Annotated[str | None, typer.Option(help="a memory configuration's name or file slug (default: the "
                                                    "split's first store)")] = None,
    dataset: Annotated[Path | None, typer.Option(help="the run's dataset file (default: RUN/dataset.json)")] = None,
) -> None:
    """Run one bench task again from the memory it started with, printing the planner's log."""
    import logging

    from iqa.evaluation.dataset import DatasetError, load_dataset
    from iqa.evaluation.replay import replay as replay_task

    logging.basicConfig(level=logging.WARNING, format="%(name)s %(levelname)s %(message)s")
    logging.getLogger("services.planner").setLevel(logging.INFO)
    try:
        ds = load_dataset(dataset or run / "dataset.json")
        episode = replay_task(ds, run, split, home, task, config)
    except (DatasetError, OSError, ValueError) as exc:
        fail(str(exc))
    typer.echo(json.dumps(asdict(episode), ensure_ascii=False))


def compare(
    run_a: Annotated[Path, typer.Argument(help="an iqa bench output folder (with episodes.json)")],
    run_b: Annotated[Path | None, typer.Argument(help="another one (default: RUN_A again)")] = None,
    config_a: Annotated[str | None, typer.Option(help="RUN_A's configuration (default: its only one)")] = None,
    config_b: Annotated[str | None, typer.Option(help="RUN_B's configuration (default: its only one)")] = None,
    label_a: Annotated[str | None, typer.Option(help="column name of A (default: its configuration, or RUN_A "
                                                     "if both have the same)")] = None,
    label_b: Annotated[str | None, typer.Option(help="column name of B (likewise)")] = None,
) -> None:
    """Two configurations on the tasks both answered: right answers and mean steps per job, differing answers."""
    from iqa.evaluation.bench import EPISODES_FILE
    from iqa.evaluation.resume import ResumeError, load_episodes
    from iqa.evaluation.side_by_side import CompareError, comparison_markdown, only_config, pair_episodes

    run_b = run_b or run_a
    for run in (run_a, run_b):
        if not (run / EPISODES_FILE).is_file():
            fail(f"{run}: no {EPISODES_FILE} (not an iqa bench output folder)")
    try:
        a, b = load_episodes(run_a), load_episodes(run_b)
        name_a, name_b = only_config(a, config_a), only_config(b, config_b)
        pairs = pair_episodes(a, b, name_a, name_b)
    except (CompareError, ResumeError) as exc:
        fail(str(exc))
    default_a, default_b = (name_a, name_b) if name_a != name_b else (str(run_a), str(run_b))
    typer.echo(comparison_markdown(pairs, label_a or default_a, label_b or default_b), nl=False)
