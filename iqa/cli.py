"""The `iqa` command: launch and inspect the stack, record runs."""

from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path
from typing import Annotated

import typer

from bus.security import SecurityError, exposure_error, insecure_warning
from bus.settings import DEFAULT_ENDPOINT, BusSettings
from iqa.bench_commands import bench, compare, replay, results_app
from iqa.cliopts import (
    EndpointOpt,
    RobotOpt,
    RoleOpt,
    RunDirOpt,
    SecureOpt,
    TopicArg,
    bus_settings,
    connect,
    readable_topic,
)
from iqa.detector_commands import eval_app, train_app
from iqa.exits import fail
from iqa.graph_commands import logs, nodes, restart, service_app, topics_app
from iqa.secure_commands import secure_app
from schemas.registry import Role, ServiceName

app = typer.Typer(help="memorial-iqa: a home robot that answers questions, with a memory of the home.",
                  no_args_is_help=True, add_completion=False)


@app.command()
def up(
    endpoint: EndpointOpt = DEFAULT_ENDPOINT,
    robot: RobotOpt = "robot0",
    run_dir: RunDirOpt = None,
    timeout: Annotated[float, typer.Option(help="seconds to wait for every liveliness token")] = 90.0,
    secure: SecureOpt = None,
    insecure: Annotated[bool, typer.Option("--insecure", help="listen beyond loopback in plain TCP, with no "
                                           "authentication (anyone who reaches the port controls the robot)")
                        ] = False,
) -> None:
    """Start the router and every service under supervisord; wait until each one's token is up."""
    from bus.credentials import CredentialsError, SecureDir
    from bus.liveliness import TokenWatch
    from bus.session import Bus, BusError
    from iqa import launch

    try:
        refusal = exposure_error(endpoint, secure is not None, insecure)
    except SecurityError as exc:
        fail(str(exc), code=2)
    if refusal is not None:
        fail(refusal, code=2)
    if secure is not None:
        try:
            folder = SecureDir(secure)
            folder.router.checked()
            folder.role(Role.ROBOT).checked()
        except CredentialsError as exc:
            fail(str(exc), code=2)
    if (warning := insecure_warning(endpoint, secure is not None)) is not None:
        typer.secho(f"warning: {warning}", fg=typer.colors.YELLOW, err=True)
    listen = BusSettings(endpoint=endpoint, robot=robot, secure_dir=secure.resolve() if secure else None,
                         insecure=insecure)
    stack = launch.load_stack()
    run_dir = run_dir or launch.default_run_dir(endpoint)
    try:
        sup = launch.start(stack, listen, run_dir)
    except launch.LaunchError as exc:
        fail(str(exc))
    deadline = time.monotonic() + timeout
    # the router was started a moment ago and may take longer than a client's usual wait on a busy machine
    joiner = bus_settings(endpoint, robot, secure, Role.ROBOT if secure else None).model_copy(
        update={"connect_timeout_s": min(timeout, 600.0)})
    try:
        joined = Bus(joiner, "iqa_up")
    except BusError as exc:
        typer.echo(f"--- router log ---\n{launch.log_tail(run_dir, 'router')}", err=True)
        fail(f"{exc}; the stack was started, stop it with `iqa down` (logs in {run_dir})")
    with joined as bus:
        watch = TokenWatch(bus, stack.services)
        missing = set(stack.services)
        while missing and time.monotonic() < deadline:
            missing = watch.wait_all(min(2.0, max(deadline - time.monotonic(), 0.0)))
            if missing and sup.ended():  # a process that cannot start will not bring its token
                break
        watch.close()
    if missing and (ended := sup.ended()):
        reasons = "; ".join(f"{name}: {launch.start_failure(run_dir, name)}" for name in ended)
        fail(f"cannot start {', '.join(ended)} ({reasons}); the rest is up, stop it with `iqa down` "
             f"(logs in {run_dir})")
    if missing:
        for name in sorted(missing):
            typer.echo(f"--- {name} log ---\n{launch.log_tail(run_dir, name)}", err=True)
        fail(f"not up after {timeout:.0f} s: {', '.join(sorted(missing))} (logs in {run_dir})")
    typer.echo(f"stack up on {endpoint}: {', '.join(stack.services)} (logs in {run_dir})")


@app.command()
def down(endpoint: EndpointOpt = DEFAULT_ENDPOINT, run_dir: RunDirOpt = None) -> None:
    """Stop every service and the router."""
    from iqa import launch

    sup = launch.Supervisor(run_dir or launch.default_run_dir(endpoint))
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
    secure: SecureOpt = None,
    role: RoleOpt = None,
    remote: Annotated[bool, typer.Option("--remote", help="ask the bus only, not this machine's process manager "
                                         "(for a stack on another machine; implied by a remote role)")] = False,
) -> None:
    """Each process's state and whether its liveliness token is up."""
    from iqa import launch
    from iqa.stackstate import ProcessState, latest_states

    settings = bus_settings(endpoint, robot, secure, role)
    remote = remote or settings.role is not Role.ROBOT
    services = launch.load_stack().services
    sup = launch.Supervisor(run_dir or launch.default_run_dir(endpoint))
    if not remote and not sup.running():
        fail(f"no stack is running from {sup.run_dir} (for a stack on another machine, pass --remote)")
    with connect(settings, "iqa_status") as bus:
        alive = bus.alive_processes()
        states = latest_states(bus, services) if remote else {}
    if remote:
        unknown = ProcessState("UNKNOWN", "")
        rows = [{"name": name, "state": states.get(name, unknown).state, "pid": None,
                 "detail": states.get(name, unknown).detail, "token": name in alive} for name in services]
    else:
        rows = [
            {"name": p["name"], "state": p["statename"], "pid": p["pid"],
             "detail": (f"{p['description']}: {launch.start_failure(sup.run_dir, p['name'])}"
                        if p["statename"] in ("EXITED", "FATAL") else p["description"]),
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
def echo(
    topic: TopicArg,
    endpoint: EndpointOpt = DEFAULT_ENDPOINT,
    robot: RobotOpt = "robot0",
    secure: SecureOpt = None,
    role: RoleOpt = None,
    count: Annotated[int, typer.Option("-n", help="stop after this many messages (0 = forever)")] = 1,
    timeout: Annotated[float, typer.Option(help="give up after this many seconds without a message")] = 10.0,
) -> None:
    """Print decoded messages of a topic."""
    from iqa.msgfmt import message_summary

    settings = bus_settings(endpoint, robot, secure, role)
    readable_topic(topic, settings)
    got = threading.Semaphore(0)
    seen = [0]

    def on_sample(sample) -> None:
        seen[0] += 1
        typer.echo(json.dumps(message_summary(sample.msg), default=str))
        got.release()

    with connect(settings, "iqa_echo") as bus:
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
    secure: SecureOpt = None,
    role: RoleOpt = None,
    duration: Annotated[float, typer.Option(help="seconds to record (wall time)")] = 10.0,
    labels: Annotated[bool, typer.Option("--labels", help="the camera's instance labels too (raw, large)")] = False,
) -> None:
    """Record what the robot senses and thinks into a rerun file: camera, scans, poses, maps, detections, tracks,
    the planner's state."""
    import signal

    from iqa.record import record as run_record

    if file.suffix != ".rrd":
        fail(f"the recording file must end in .rrd, got {file.name}")
    file.parent.mkdir(parents=True, exist_ok=True)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    with connect(bus_settings(endpoint, robot, secure, role), "iqa_record") as bus:
        counts = run_record(bus, file, duration, stop, labels)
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
    secure: SecureOpt = None,
    role: RoleOpt = None,
    as_json: Annotated[bool, typer.Option("--json")] = False,
    timeout: Annotated[float, typer.Option(help="seconds to wait for the answer")] = 900.0,
) -> None:
    """Ask the robot a question: it explores, answers, and remembers."""
    from bus.session import BusError
    from schemas import registry
    from schemas.types import new

    with connect(bus_settings(endpoint, robot, secure, role), "iqa_ask") as bus:
        try:
            request = new(f"{registry.ASK_QUESTION}_Request", question=question, task_id="")
            r = bus.call(ServiceName.ASK, request, timeout)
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
app.add_typer(topics_app, name="topics")
app.add_typer(service_app, name="service")
app.command()(nodes)
app.command()(logs)
app.command()(restart)
app.add_typer(train_app, name="train")
app.add_typer(eval_app, name="eval")
app.add_typer(results_app, name="results")
app.add_typer(secure_app, name="secure")
app.command()(bench)
app.command()(replay)
app.command()(compare)


@maps_app.command("watch")
def maps_watch(
    endpoint: EndpointOpt = DEFAULT_ENDPOINT,
    robot: RobotOpt = "robot0",
    secure: SecureOpt = None,
    role: RoleOpt = None,
    count: Annotated[int, typer.Option("-n", help="stop after this many updates (0 = until --timeout)")] = 0,
    timeout: Annotated[float, typer.Option(help="seconds to watch")] = 30.0,
    png: Annotated[Path | None, typer.Option(help="folder for a PNG snapshot of every update")] = None,
) -> None:
    """Print occupancy, semantic and memorial map updates (size, age, classes seen) as they arrive."""
    from iqa.mapwatch import watch

    with connect(bus_settings(endpoint, robot, secure, role), "iqa_maps_watch") as bus:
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
    scene_file: Annotated[Path | None, typer.Option(
        "--scene", help="the home's scene file (YAML), drawn under the maps (default: the default home's, for the "
        "home 'default')")] = None,
    last: Annotated[int, typer.Option(help="the last N tasks, one panel each")] = 6,
) -> None:
    """Render a class's memorial map after each task as pseudocolor pictures over the home's layout."""
    from iqa.memoryviz import memorial_sequence_png
    from services.mapping.store import MemoryStoreError
    from world.scene import DEFAULT_SCENE, SceneError, load_scene

    if not 1 <= last <= 60:
        fail(f"--last must be in 1..60, got {last}")
    try:
        scene = load_scene(scene_file or DEFAULT_SCENE) if scene_file or home == "default" else None
    except SceneError as exc:
        fail(f"--scene {scene_file}: {exc}")

    if not 0.0 < lam <= 1.0:
        fail(f"--lambda must be in (0, 1], got {lam}")
    if decay not in ("uniform", "observed"):
        fail(f"--decay must be uniform or observed, got {decay!r}")
    if not store.exists():
        fail(f"no memorial store at {store}")
    try:
        path = memorial_sequence_png(store, home, cls, lam, out, decay, last, scene)
    except (KeyError, ValueError, MemoryStoreError) as exc:
        fail(str(exc.args[0] if exc.args else exc))
    typer.echo(f"wrote {path}")


@app.command()
def demo(
    endpoint: EndpointOpt = "tcp/127.0.0.1:7447",
    out: Annotated[Path, typer.Option(help="folder for the run's outputs")] = Path("runs"),
    arrangements: Annotated[int, typer.Option(min=1, help="arrangements of the default home")] = 3,
) -> None:
    """The main job on the default home: the thesis's three questions over several arrangements, with memory."""
    from iqa import launch
    from iqa.demo import run_demo, table

    out_dir = out / f"demo-{time.strftime('%Y%m%d-%H%M%S')}"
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
