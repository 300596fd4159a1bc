"""`iqa bench`, `iqa replay`, `iqa compare` and `iqa results`: the evaluation suite on the fast path, one of its
tasks run again, two runs side by side, and published results."""

from __future__ import annotations

import json
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Annotated

import typer

from iqa.exits import fail

results_app = typer.Typer(help="Published results: docs/results/*.json and the tables the docs quote.",
                          no_args_is_help=True)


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
                                                  "stop), oracle, learned, habits (the ceiling: the "
                                                  "home's habits known)")] = None,
    lambdas: Annotated[str | None, typer.Option(help="the default suite's λ values, comma-separated "
                                                     "(default: 1, 0.75, 0.5, 0.25)")] = None,
    policy: Annotated[str | None, typer.Option(help="planner policy settings changed for every configuration, "
                                                    "name=value comma-separated (e.g. early_stop_counting=false)")
                      ] = None,
    semantic: Annotated[str | None, typer.Option(help="semantic map settings changed for every configuration, "
                                                      "name=value comma-separated (e.g. min_detection_rate=0.6)")
                        ] = None,
    detector: Annotated[str | None, typer.Option(help="detector settings changed for the configurations whose "
                                                      "detector reads them, name=value comma-separated (e.g. "
                                                      "score_threshold=0.4; the oracle detector reads only "
                                                      "min_pixels)")] = None,
    oracle_camera: Annotated[str, typer.Option(help="camera WxH of the configurations that see through the "
                                                    "oracle (its pixel rules are set for 160x120 and scale); "
                                                    "'robot': the sim bridge's camera")] = "160x120",
    learned_camera: Annotated[str, typer.Option(help="camera WxH of the configurations that see through the "
                                                     "learned detector; 'robot': the sim bridge's camera (320x240)")
                              ] = "robot",
    learned_camera_hz: Annotated[float, typer.Option(min=0.0, help="frames per second of the camera of the "
                                                     "configurations that see through the learned detector (2.5 "
                                                     "answers as the robot's 5: docs/results.md); 0: the sim "
                                                     "bridge's rate")] = 2.5,
    resume: Annotated[bool, typer.Option(help="continue the stopped run in --out (same options and code): its "
                                              "finished (split, home, configuration) jobs are kept, the others "
                                              "run again")] = False,
    publish: Annotated[str | None, typer.Option(help="after a complete run, write its results as "
                                                     "docs/results/NAME.json (as `iqa results publish`)")] = None,
    ray: Annotated[str | None, typer.Option(help="run the jobs as tasks of the Ray cluster at this address "
                                                 "(host:port of its head; 'local': a Ray started here with "
                                                 "--workers CPUs) instead of --workers processes; needs "
                                                 "pip install -e '.[cluster]' (docs/cluster.md)")] = None,
    ray_token: Annotated[Path | None, typer.Option(help="the file holding the Ray cluster's token (mode 600; "
                                                        "default: $RAY_AUTH_TOKEN_PATH or ~/.ray/auth_token)")
                         ] = None,
    ray_insecure: Annotated[bool, typer.Option(help="join a Ray cluster that runs without authentication (anyone "
                                                    "who reaches it can run code on it)")] = False,
) -> None:
    """Run the evaluation suite on the fast path: accuracy and episode length per configuration."""
    from iqa.evaluation.suite import SuiteError, SuiteOptions, run_suite

    options = SuiteOptions(suite=suite, out=out, dataset=dataset, seed=seed, tasks_per_home=tasks_per_home,
                           homes=homes, splits=splits, workers=workers, memory_mode=memory_mode,
                           perception=perception, only=only, lambdas=lambdas, policy=policy, semantic=semantic,
                           detector=detector, oracle_camera=oracle_camera, learned_camera=learned_camera,
                           learned_camera_hz=learned_camera_hz,
                           resume=resume, ray=ray, ray_token=ray_token, ray_insecure=ray_insecure)
    bar = _Bar()
    try:
        run = run_suite(options, "iqa " + " ".join(sys.argv[1:]), bar, publish)
    except SuiteError as exc:
        bar.close()
        fail(str(exc))
    finally:
        bar.close()
    typer.echo(run.tables)
    typer.echo(f"{run.episodes} episodes in {run.seconds:.0f} s ({run.episodes / max(run.seconds, 1e-9):.2f} per "
               "second" + (f", {run.parts} parts" if run.parts > 1 else "") + f"); outputs in {run.out}")
    if run.failed_jobs:
        fail(f"{len(run.failed_jobs)} of {run.jobs} jobs failed (their homes' episodes are missing from the results"
             + ("; not published" if publish else "") + "):\n  " + "\n  ".join(run.failed_jobs))
    if run.published is not None:
        typer.echo(f"published {run.published}")


class _Bar:
    """The bench's progress in episodes, with this run's episodes per second and the time left, shown from the
    first report of the run on."""

    def __init__(self) -> None:
        self.progress = None
        self.task = None
        self.first = 0
        self.started = 0.0

    def __call__(self, what: str, done: int, total: int) -> None:
        import time

        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        if self.progress is None:
            self.first, self.started = done, time.perf_counter()
            self.progress = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                     TextColumn("{task.fields[rate]}"), TimeRemainingColumn(),
                                     speed_estimate_period=3600.0)
            self.progress.start()
            self.task = self.progress.add_task(what, total=total, completed=done, rate="")
        else:
            seconds = max(time.perf_counter() - self.started, 1e-9)
            self.progress.update(self.task, completed=done,
                                 rate=f"{(done - self.first) / seconds:.3f} episodes/s")

    def close(self) -> None:
        if self.progress is not None:
            self.progress.stop()
            self.progress = None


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
    from iqa.evaluation.records import EPISODES_FILE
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


@results_app.command("publish")
def results_publish(
    run: Annotated[Path, typer.Argument(help="an iqa bench output folder (with results.json)")],
    name: Annotated[str, typer.Argument(help="the file's name: docs/results/NAME.json (replaced if it exists)")],
) -> None:
    """Write a bench run's results as docs/results/NAME.json (the committed, machine-readable results)."""
    from iqa.evaluation.published import PublishError, publish

    try:
        path = publish(run, name)
    except PublishError as exc:
        fail(str(exc))
    typer.echo(f"published {path}")


@results_app.command("table")
def results_table(
    files: Annotated[list[Path], typer.Argument(help="published results files (docs/results/*.json)")],
    block: Annotated[bool, typer.Option(help="inside the docs' markers, to paste into docs/results.md")] = False,
) -> None:
    """Markdown headline tables of published results (accuracy by question type, mean steps, early-stop rate)."""
    from iqa.evaluation.published import END, PublishError, table_of

    try:
        text = table_of(files)
    except PublishError as exc:
        fail(str(exc))
    if block:
        text = f"<!-- results:begin {' '.join(p.name for p in files)} -->\n{text}{END}\n"
    typer.echo(text, nl=False)
