"""The `iqa` command: launch and inspect the stack, record runs."""

from __future__ import annotations

import json
import sys
import threading
from dataclasses import asdict
from pathlib import Path
from typing import Annotated

import typer

from iqa.detector_commands import eval_app, train_app
from iqa.settings import DEFAULT_ENDPOINT, BusSettings

app = typer.Typer(help="memorial-iqa: a home robot that answers questions, with a memory of the home.",
                  no_args_is_help=True, add_completion=False)

EndpointOpt = Annotated[str, typer.Option("--endpoint", "--connect", help="router endpoint")]
RunDirOpt = Annotated[Path | None, typer.Option(help="folder of the stack's config, socket and logs")]
RobotOpt = Annotated[str, typer.Option(help="robot namespace")]


def bus_settings(endpoint: str, robot: str = "robot0") -> BusSettings:
    """Bus settings from the command line (the environment fills the rest)."""
    return BusSettings(endpoint=endpoint, robot=robot)


def fail(message: str, code: int = 1) -> None:
    """Print an error and exit non-zero."""
    typer.secho(f"error: {message}", fg=typer.colors.RED, err=True)
    raise typer.Exit(code)


@app.command()
def up(
    endpoint: EndpointOpt = DEFAULT_ENDPOINT,
    robot: RobotOpt = "robot0",
    run_dir: RunDirOpt = None,
    timeout: Annotated[float, typer.Option(help="seconds to wait for every liveliness token")] = 90.0,
) -> None:
    """Start the router and every service under supervisord; wait until each one's token is up."""
    from iqa import launch
    from iqa.bus import Bus

    settings = bus_settings(endpoint, robot)
    stack = launch.load_stack()
    run_dir = run_dir or launch.default_run_dir(settings)
    try:
        launch.start(stack, settings, run_dir)
    except launch.LaunchError as exc:
        fail(str(exc))
    with Bus(settings, "iqa-up") as bus:
        watch = launch.TokenWatch(bus, stack.services)
        missing = watch.wait_all(timeout)
        watch.close()
    if missing:
        for name in sorted(missing):
            typer.echo(f"--- {name} log ---\n{launch.log_tail(run_dir, name)}", err=True)
        fail(f"not up after {timeout:.0f} s: {', '.join(sorted(missing))} (logs in {run_dir})")
    typer.echo(f"stack up on {endpoint}: {', '.join(stack.services)} (logs in {run_dir})")


@app.command()
def down(endpoint: EndpointOpt = DEFAULT_ENDPOINT, run_dir: RunDirOpt = None) -> None:
    """Stop every service and the router."""
    from iqa import launch

    sup = launch.Supervisor(run_dir or launch.default_run_dir(bus_settings(endpoint)))
    if not sup.running():
        fail(f"no stack is running from {sup.run_dir}")
    sup.shutdown()
    typer.echo("stack stopped")


@app.command()
def status(
    endpoint: EndpointOpt = DEFAULT_ENDPOINT,
    robot: RobotOpt = "robot0",
    run_dir: RunDirOpt = None,
    as_json: Annotated[bool, typer.Option("--json")] = False,
) -> None:
    """Each process's supervisor state and whether its liveliness token is up."""
    from iqa import launch
    from iqa.bus import Bus

    settings = bus_settings(endpoint, robot)
    sup = launch.Supervisor(run_dir or launch.default_run_dir(settings))
    if not sup.running():
        fail(f"no stack is running from {sup.run_dir}")
    with Bus(settings, "iqa-status") as bus:
        alive = bus.alive_processes()
    rows = [
        {"name": p["name"], "state": p["statename"], "pid": p["pid"], "detail": p["description"],
         "token": p["name"] in alive if p["name"] != "router" else None}
        for p in sup.processes()
    ]
    if as_json:
        typer.echo(json.dumps(rows, indent=2))
        return
    for r in rows:
        token = {True: "token up", False: "NO TOKEN", None: ""}[r["token"]]
        typer.echo(f"{r['name']:<14}{r['state']:<10}{token:<10}{r['detail']}")


@app.command()
def topics(
    endpoint: EndpointOpt = DEFAULT_ENDPOINT,
    robot: RobotOpt = "robot0",
    as_json: Annotated[bool, typer.Option("--json")] = False,
) -> None:
    """Live topics and services with their types (from the ROS 2 graph tokens)."""
    from iqa.bus import Bus
    from schemas.graph import ros_type_name

    with Bus(bus_settings(endpoint, robot), "iqa-topics") as bus:
        entries = bus.graph()
    kinds = {"MP": "topic", "SS": "service"}
    rows = sorted({(kinds[e.kind], e.name, ros_type_name(e.dds_type)) for e in entries if e.kind in kinds})
    if as_json:
        typer.echo(json.dumps([{"kind": k, "name": n, "type": t} for k, n, t in rows], indent=2))
        return
    if not rows:
        fail(f"nothing is published on {endpoint} (is the stack up?)")
    for kind, name, type_name in rows:
        typer.echo(f"{kind:<8}{name:<44}{type_name}")


@app.command()
def echo(
    topic: Annotated[str, typer.Argument(help="topic name under the robot namespace, e.g. scan_front")],
    endpoint: EndpointOpt = DEFAULT_ENDPOINT,
    robot: RobotOpt = "robot0",
    count: Annotated[int, typer.Option("-n", help="stop after this many messages (0 = forever)")] = 1,
    timeout: Annotated[float, typer.Option(help="give up after this many seconds without a message")] = 10.0,
) -> None:
    """Print decoded messages of a topic."""
    from iqa.bus import Bus
    from iqa.msgfmt import message_summary
    from schemas import registry

    try:
        registry.topic(topic)
    except KeyError as exc:
        fail(str(exc.args[0]))
    got = threading.Semaphore(0)
    seen = [0]

    def on_sample(sample) -> None:
        seen[0] += 1
        typer.echo(json.dumps(message_summary(sample.msg), default=str))
        got.release()

    with Bus(bus_settings(endpoint, robot), "iqa-echo") as bus:
        bus.subscribe(topic, on_sample)
        while count == 0 or seen[0] < count:
            if not got.acquire(timeout=timeout):
                fail(f"no message on {topic} within {timeout:.0f} s")
    sys.stdout.flush()


@app.command()
def record(
    file: Annotated[Path, typer.Argument(help="the .rrd file to write")],
    endpoint: EndpointOpt = DEFAULT_ENDPOINT,
    robot: RobotOpt = "robot0",
    duration: Annotated[float, typer.Option(help="seconds to record (wall time)")] = 10.0,
) -> None:
    """Record the robot model, scans, camera, poses and scene into a rerun file."""
    import signal

    from iqa.bus import Bus
    from iqa.record import record as run_record

    if file.suffix != ".rrd":
        fail(f"the recording file must end in .rrd, got {file.name}")
    file.parent.mkdir(parents=True, exist_ok=True)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    with Bus(bus_settings(endpoint, robot), "iqa-record") as bus:
        counts = run_record(bus, file, duration, stop)
    if not counts:
        fail(f"nothing arrived on {endpoint} in {duration:.0f} s (is the stack up?); {file} is empty")
    summary = ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
    typer.echo(f"recorded {file}: {summary}")


@app.command()
def parse(
    question: Annotated[str, typer.Argument(help='e.g. "Is there a mug in the microwave?"')],
    as_json: Annotated[bool, typer.Option("--json")] = False,
) -> None:
    """Parse a question into its type, object and container; refuse clearly what is not supported."""
    from services.planner.question import QuestionError, parse_question

    try:
        q = parse_question(question)
    except QuestionError as exc:
        fail(str(exc), code=2)
    if as_json:
        typer.echo(json.dumps(q.to_json()))
    else:
        typer.echo(f"type {q.type}, object {q.object}" + (f", container {q.container}" if q.container else ""))


@app.command()
def ask(
    question: Annotated[str, typer.Argument(help='e.g. "Is there an apple in the room?"')],
    endpoint: EndpointOpt = DEFAULT_ENDPOINT,
    robot: RobotOpt = "robot0",
    as_json: Annotated[bool, typer.Option("--json")] = False,
    timeout: Annotated[float, typer.Option(help="seconds to wait for the answer")] = 900.0,
) -> None:
    """Ask the robot a question: it explores, answers, and remembers."""
    from iqa.bus import Bus, BusError
    from schemas import registry
    from schemas.types import new

    with Bus(bus_settings(endpoint, robot), "iqa-ask") as bus:
        try:
            r = bus.call("qa/ask", new(f"{registry.ASK_QUESTION}_Request", question=question, task_id=""), timeout)
        except BusError as exc:
            fail(str(exc))
    if not r.success:
        fail(r.message, code=2)
    record = {"question": question, "type": r.type, "object": r.object, "container": r.container or None,
              "answer": r.answer, "steps": r.steps, "path_length": round(r.path_length, 3),
              "sim_time": round(r.sim_time, 3), "early_stop": r.early_stop, "visited": list(r.visited)}
    if as_json:
        typer.echo(json.dumps(record))
        return
    typer.echo(f"{r.answer}  ({r.steps} steps, {r.path_length:.2f} m, {r.sim_time:.1f} s sim, "
               f"early stop {'yes' if r.early_stop else 'no'}; looked at {', '.join(r.visited) or 'nothing'})")


maps_app = typer.Typer(help="Maps: watch updates from the bus, picture the memorial map.", no_args_is_help=True)
app.add_typer(maps_app, name="maps")
app.add_typer(train_app, name="train")
app.add_typer(eval_app, name="eval")


@maps_app.command("watch")
def maps_watch(
    endpoint: EndpointOpt = DEFAULT_ENDPOINT,
    robot: RobotOpt = "robot0",
    count: Annotated[int, typer.Option("-n", help="stop after this many updates (0 = until --timeout)")] = 0,
    timeout: Annotated[float, typer.Option(help="seconds to watch")] = 30.0,
    png: Annotated[Path | None, typer.Option(help="folder for a PNG snapshot of every update")] = None,
) -> None:
    """Print occupancy, semantic and memorial map updates (size, age, classes seen) as they arrive."""
    from iqa.bus import Bus
    from iqa.mapwatch import watch

    with Bus(bus_settings(endpoint, robot), "iqa-maps-watch") as bus:
        got = watch(bus, lambda u: typer.echo(u.line()), count, timeout, png)
    if not got:
        fail(f"no map arrived from {endpoint} within {timeout:.0f} s (is mapping up?)")


@maps_app.command("show")
def maps_show(
    cls: Annotated[str, typer.Argument(help='object class, e.g. "apple"')],
    store: Annotated[Path, typer.Option(help="the memorial store (SQLite) of the stack")],
    home: Annotated[str, typer.Option(help="home name in the store")] = "default",
    lam: Annotated[float, typer.Option("--lambda", help="decay λ of eq. 3.2 (1 = no memory)")] = 0.5,
    decay: Annotated[str, typer.Option(help="uniform or observed")] = "uniform",
    out: Annotated[Path, typer.Option(help="PNG file to write")] = Path("runs/memorial.png"),
) -> None:
    """Render a class's memorial map after each task as pseudocolor pictures."""
    from iqa.memoryviz import memorial_sequence_png
    from services.mapping.store import MemoryStoreError

    if not 0.0 < lam <= 1.0:
        fail(f"--lambda must be in (0, 1], got {lam}")
    if decay not in ("uniform", "observed"):
        fail(f"--decay must be uniform or observed, got {decay!r}")
    if not store.exists():
        fail(f"no memorial store at {store}")
    try:
        path = memorial_sequence_png(store, home, cls, lam, out, decay)
    except (KeyError, ValueError, MemoryStoreError) as exc:
        fail(str(exc.args[0] if exc.args else exc))
    typer.echo(f"wrote {path}")


@app.command()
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
    resume: Annotated[bool, typer.Option(help="continue the stopped run in --out (same options and code): its "
                                              "finished (split, home) jobs are kept, the others run again")
                      ] = False,
) -> None:
    """Run the evaluation suite on the fast path: accuracy and episode length per configuration."""
    import platform
    import sys
    import time as _time
    from dataclasses import replace

    from rich.progress import Progress

    from iqa.evaluation import memories
    from iqa.evaluation import resume as resumption
    from iqa.evaluation.bench import (
        LAMBDAS,
        Config,
        default_configs,
        learned_configs,
        parse_camera,
        parse_policy,
        parse_semantic,
        run_bench,
        select_configs,
        select_tasks,
        write_episodes,
        write_outputs,
    )
    from iqa.evaluation.dataset import SPLITS, DatasetError, generate_dataset, load_dataset, save_dataset

    if suite not in ("smoke", "default"):
        fail(f"--suite must be smoke or default, got {suite!r}")
    if memory_mode not in ("thesis", "prior", "none"):
        fail(f"--memory-mode must be thesis, prior or none, got {memory_mode!r}")
    if perception not in ("oracle", "learned", "both"):
        fail(f"--perception must be oracle, learned or both, got {perception!r}")
    run_splits = [sp.strip() for sp in splits.split(",") if sp.strip()]
    test_splits = [sp for sp in SPLITS if sp != "train"]
    if not run_splits or any(sp not in test_splits for sp in run_splits):
        fail(f"--splits must name {' and/or '.join(test_splits)}, got {splits!r}")
    if lambdas is not None and suite == "smoke":
        fail("--lambdas applies to the default suite (the smoke suite runs λ = 1 and 0.5)")
    try:
        if dataset is not None:
            ds = load_dataset(dataset)
        elif suite == "smoke":
            ds = generate_dataset(seed, train_homes=1, test_homes=2, tasks_per_home=4)
        else:
            ds = generate_dataset(seed)
    except (DatasetError, OSError) as exc:
        fail(str(exc))
    def parse_lambdas(text: str | None) -> tuple[float, ...]:
        if text is None:
            return LAMBDAS
        try:
            values = tuple(float(v) for v in text.split(",") if v.strip())
        except ValueError:
            fail(f"--lambdas must be numbers separated by commas, got {text!r}")
        if not values or any(not 0.0 < v <= 1.0 for v in values):
            fail(f"--lambdas must each satisfy 0 < λ ≤ 1, got {text!r}")
        return values

    per_home = tasks_per_home if tasks_per_home is not None else (2 if suite == "smoke" else None)
    full, ds = ds, select_tasks(ds, per_home)
    test_homes = [h.name for h in ds.homes if h.split == "test"]
    wanted = test_homes if homes is None else [h.strip() for h in homes.split(",") if h.strip()]
    unknown = [h for h in wanted if h not in test_homes]
    if unknown or not wanted:
        fail(f"--homes: not a test home: {', '.join(unknown) or repr(homes)}; there are {', '.join(test_homes)}")
    if suite == "smoke":
        configs = [Config(1.0, False, memory_mode), Config(0.5, True, memory_mode),
                   Config(1.0, False, memory_mode, agent="oracle")]
    else:
        configs = default_configs(parse_lambdas(lambdas), memory_mode=memory_mode)
    if perception == "learned":
        configs = [c if c.agent == "oracle" else replace(c, perception="learned") for c in configs]
    elif perception == "both":
        configs += learned_configs(memory_mode)
    if only is not None:
        try:
            configs = select_configs(configs, [k.strip() for k in only.split(",") if k.strip()])
        except ValueError as exc:
            fail(str(exc))
        if not configs:
            fail(f"--only {only!r} leaves no configuration (with --perception {perception})")
    if policy is not None:
        try:
            changes = parse_policy(policy)
        except ValueError as exc:
            fail(str(exc))
        configs = [c if c.agent == "oracle" else replace(c, policy=changes) for c in configs]
    if semantic is not None:
        try:
            map_changes = parse_semantic(semantic)
        except ValueError as exc:
            fail(str(exc))
        configs = [c if c.agent == "oracle" else replace(c, semantic=map_changes) for c in configs]
    if oracle_camera != "robot":
        try:
            parse_camera(oracle_camera)
        except ValueError as exc:
            fail(f"--oracle-camera: {exc}")
        configs = [replace(c, camera=oracle_camera) if c.perception == "oracle" else c for c in configs]
    out.mkdir(parents=True, exist_ok=True)
    save_dataset(full, out / "dataset.json")  # what `iqa replay` runs a task of again
    plan = resumption.plan_of(ds, configs, run_splits, wanted)
    parts: list[dict[str, float]] = []
    earlier, skip = [], set()
    if resume:
        try:
            parts = resumption.load_plan(out, plan)
            earlier = resumption.load_episodes(out)
        except resumption.ResumeError as exc:
            fail(str(exc))
        skip = resumption.finished_jobs(out, ds, configs, run_splits, wanted, earlier)
        unfinished = [(sp, h) for sp in run_splits for h in wanted if (sp, h) not in skip]
        resumption.forget_unfinished(out, configs, unfinished)
    else:
        memories.clear(out)
    kept = sum(1 for e in earlier if (e.split, e.home) in skip)
    before = sum(float(p.get("seconds", 0.0)) for p in parts)
    started = _time.perf_counter()

    def keep(eps: list) -> None:
        """Episodes on disk as they come, and this part of the run in the plan."""
        write_episodes(out / "episodes.json", eps)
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


@app.command()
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


@app.command()
def demo(
    endpoint: EndpointOpt = "tcp/127.0.0.1:7447",
    out: Annotated[Path, typer.Option(help="folder for the run's outputs")] = Path("runs"),
    arrangements: Annotated[int, typer.Option(min=1, help="arrangements of the default home")] = 3,
) -> None:
    """The main job on the default home: the thesis's three questions over several arrangements, with memory."""
    import time as _time

    from iqa import launch
    from iqa.demo import run_demo, table

    out_dir = out / f"demo-{_time.strftime('%Y%m%d-%H%M%S')}"
    try:
        rows = run_demo(bus_settings(endpoint), out_dir, out_dir / "stack", arrangements, typer.echo)
    except (launch.LaunchError, RuntimeError) as exc:
        fail(str(exc))
    typer.echo(table(rows))
    typer.echo(f"outputs in {out_dir}: demo.rrd, memorial_*.png, answers.json, stack/ (logs, memory)")


def main() -> None:
    """Console entry point."""
    app()


if __name__ == "__main__":
    main()
