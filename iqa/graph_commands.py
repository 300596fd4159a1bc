"""`iqa nodes`, `iqa topics [hz|info]`, `iqa service call`, `iqa logs`, `iqa restart`: the stack as `ros2` shows it."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from bus.settings import DEFAULT_ENDPOINT
from iqa.cliopts import (
    EndpointOpt,
    RobotOpt,
    RoleOpt,
    RunDirOpt,
    SecureOpt,
    TopicArg,
    bus_settings,
    connect,
    known_topic,
    readable_topic,
)
from iqa.exits import fail

topics_app = typer.Typer(help="Live topics and services; `hz` and `info` of one topic.", invoke_without_command=True)
service_app = typer.Typer(help="Call a service of the registry.", no_args_is_help=True)
JsonOpt = Annotated[bool, typer.Option("--json", help="print JSON")]
RESTART_WAIT_S = 60.0


@topics_app.callback()
def topics(
    ctx: typer.Context,
    endpoint: EndpointOpt = DEFAULT_ENDPOINT,
    robot: RobotOpt = "robot0",
    secure: SecureOpt = None,
    role: RoleOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Live topics and services with their types (from the ROS 2 graph tokens)."""
    if ctx.invoked_subcommand is not None:
        return
    from schemas.graph import ros_type_name

    with connect(bus_settings(endpoint, robot, secure, role), "iqa_topics") as bus:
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


def _stamp_of(msg: Any) -> float | None:
    """The sample's own time: its header stamp, or a clock's time; None without either."""
    from bus.rosmsg import to_seconds

    stamp = getattr(getattr(msg, "header", None), "stamp", None) or getattr(msg, "clock", None)
    return None if stamp is None else to_seconds(stamp)


@topics_app.command("hz")
def topics_hz(
    topic: TopicArg,
    endpoint: EndpointOpt = DEFAULT_ENDPOINT,
    robot: RobotOpt = "robot0",
    secure: SecureOpt = None,
    role: RoleOpt = None,
    window: Annotated[float, typer.Option(help="seconds to listen")] = 5.0,
    as_json: JsonOpt = False,
) -> None:
    """A topic's rate, by the samples' stamps (simulated time) and by their arrival here (wall time)."""
    from iqa.introspect import rate_of

    if not 0 < window <= 3600:
        fail(f"--window must be in (0, 3600] s, got {window}", code=2)
    settings = bus_settings(endpoint, robot, secure, role)
    spec = readable_topic(topic, settings)
    arrivals: list[float] = []
    stamps: list[float | None] = []
    lock = threading.Lock()

    def on_sample(sample) -> None:
        with lock:
            arrivals.append(time.monotonic())
            stamps.append(_stamp_of(sample.msg))

    with connect(settings, "iqa_topics_hz") as bus:
        bus.subscribe(spec.name, on_sample)
        time.sleep(window)
    with lock:
        if len(arrivals) < 2:
            fail(f"{len(arrivals)} message(s) on {spec.name} in {window:.0f} s: too few for a rate (is it published?)")
        rate = rate_of(list(arrivals), list(stamps))
    if as_json:
        typer.echo(json.dumps({"topic": spec.name, **rate.as_dict()}, indent=2))
        return
    by_stamp = (f"{rate.stamp_hz:.3f} Hz by stamp, {rate.missed} lost on the way" if rate.stamp_hz is not None
                else "no stamps")
    typer.echo(f"{spec.name}: {rate.samples} messages in {window:.0f} s; {by_stamp}; {rate.wall_hz:.3f} Hz wall "
               f"(gaps min {rate.wall_min_gap:.4f} s, max {rate.wall_max_gap:.4f} s, std "
               f"{rate.wall_gap_std or 0.0:.4f} s)")


@topics_app.command("info")
def topics_info(
    topic: TopicArg,
    endpoint: EndpointOpt = DEFAULT_ENDPOINT,
    robot: RobotOpt = "robot0",
    secure: SecureOpt = None,
    role: RoleOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """A topic's type, QoS and roles (from the registry) and its live publishers and subscribers (graph tokens)."""
    from iqa.introspect import topic_endpoints
    from schemas.keys import qualify

    spec = known_topic(topic)
    with connect(bus_settings(endpoint, robot, secure, role), "iqa_topics_info") as bus:
        tokens = bus.graph()
    name = qualify(spec.name, robot)
    info = {"topic": name, "type": spec.type, "doc": spec.doc,
            "qos": {"reliability": spec.qos.reliability.value, "durability": spec.qos.durability.value,
                    "depth": spec.qos.depth},
            "readers": sorted(r.value for r in spec.readers), "writers": sorted(r.value for r in spec.writers),
            **topic_endpoints(tokens, name)}
    if as_json:
        typer.echo(json.dumps(info, indent=2))
        return
    typer.echo(f"{name}: {spec.type} ({spec.doc})")
    q = info["qos"]
    typer.echo(f"QoS: {q['reliability']}, {q['durability']}, depth {q['depth']}")
    typer.echo(f"roles that may read: {', '.join(info['readers'])}; write: {', '.join(info['writers'])}")
    for kind in ("publishers", "subscribers"):
        nodes = info[kind]
        typer.echo(f"{kind} ({len(nodes)}): {', '.join(nodes) or '-'}")


def nodes(
    endpoint: EndpointOpt = DEFAULT_ENDPOINT,
    robot: RobotOpt = "robot0",
    secure: SecureOpt = None,
    role: RoleOpt = None,
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="each node's topics and services")] = False,
    as_json: JsonOpt = False,
) -> None:
    """The nodes of the ROS 2 graph (liveliness tokens) and what each publishes, subscribes, serves and calls."""
    from iqa.introspect import nodes_of

    settings = bus_settings(endpoint, robot, secure, role)
    with connect(settings, "iqa_nodes") as bus:
        me = f"/{settings.robot}/{bus.process}"
        found = nodes_of(bus.graph(), hide={me})
    if as_json:
        typer.echo(json.dumps([n.as_dict() for n in found], indent=2))
        return
    if not found:
        fail(f"no node on {endpoint} (is the stack up?)")
    for n in found:
        counts = ", ".join(f"{kind} {len(names)}" for kind, names in n.entities.items() if names)
        typer.echo(f"{n.name:<28}{counts}")
        if verbose:
            for kind, names in n.entities.items():
                for name in sorted(names):
                    typer.echo(f"    {kind:<11}{name}")


@service_app.command("call")
def service_call(
    name: Annotated[str, typer.Argument(help="service name, e.g. map/get")],
    request: Annotated[str, typer.Argument(help="the request's fields as YAML, e.g. \"{kind: semantic}\"")] = "{}",
    endpoint: EndpointOpt = DEFAULT_ENDPOINT,
    robot: RobotOpt = "robot0",
    secure: SecureOpt = None,
    role: RoleOpt = None,
    timeout: Annotated[float, typer.Option(help="seconds to wait for the reply")] = 10.0,
) -> None:
    """Call any service of the registry with a request given as YAML; print the reply as JSON."""
    import yaml

    from bus.session import BusError
    from iqa.msgfmt import message_summary
    from schemas import registry
    from schemas.types import SchemaError, from_plain

    if not 0 < timeout <= 3600:
        fail(f"--timeout must be in (0, 3600] s, got {timeout}", code=2)
    try:
        spec = registry.service(name)
    except KeyError as exc:
        fail(str(exc.args[0]), code=2)
    try:
        data = yaml.safe_load(request)
        msg = from_plain(f"{spec.type}_Request", data)
    except yaml.YAMLError as exc:
        fail(f"the request is not YAML: {exc}", code=2)
    except SchemaError as exc:
        fail(f"bad request for {spec.name}: {exc}", code=2)
    settings = bus_settings(endpoint, robot, secure, role)
    if settings.role not in spec.callers:
        fail(f"the {settings.role.value} role may not call {spec.name}; its callers: "
             f"{', '.join(sorted(r.value for r in spec.callers))}", code=2)
    with connect(settings, "iqa_service_call") as bus:
        try:
            reply = bus.call(spec.name, msg, timeout)
        except BusError as exc:
            fail(f"{spec.name}: {exc}")
    typer.echo(json.dumps(message_summary(reply), default=str))


def _process_log(run_dir: Path, name: str) -> Path:
    from iqa import launch

    known = launch.load_stack().processes
    if name not in known:
        fail(f"unknown process {name!r}; the stack's: {', '.join(known)}", code=2)
    return run_dir / f"{name}.log"


def logs(
    name: Annotated[str, typer.Argument(help="process of the stack, e.g. planner")],
    endpoint: EndpointOpt = DEFAULT_ENDPOINT,
    run_dir: RunDirOpt = None,
    lines: Annotated[int, typer.Option("-n", help="last lines to print")] = 20,
    follow: Annotated[bool, typer.Option("--follow", "-f", help="keep printing new lines (Ctrl-C ends)")] = False,
) -> None:
    """A process's log from this machine's stack: its last lines, or followed."""
    from iqa import launch

    folder = run_dir or launch.default_run_dir(endpoint)
    path = _process_log(folder, name)
    if not path.exists():
        fail(f"no log at {path} (is the stack running from {folder}?)")
    typer.echo(launch.log_tail(folder, name, max(lines, 0)))
    if not follow:
        return
    with path.open("rb") as f:
        f.seek(0, 2)
        try:
            while True:
                chunk = f.read()
                if chunk:
                    typer.echo(chunk.decode(errors="replace"), nl=False)
                elif path.exists() and path.stat().st_size < f.tell():  # rotated or truncated: from the start
                    f.seek(0)
                else:
                    time.sleep(0.2)
        except KeyboardInterrupt:
            return


def restart(
    name: Annotated[str, typer.Argument(help="process of the stack, e.g. planner")],
    endpoint: EndpointOpt = DEFAULT_ENDPOINT,
    run_dir: RunDirOpt = None,
) -> None:
    """Restart one process of this machine's stack and wait until it is back (its liveliness token up)."""
    from iqa import launch

    sup = launch.Supervisor(run_dir or launch.default_run_dir(endpoint))
    _process_log(sup.run_dir, name)
    if not sup.running():
        fail(f"no stack is running from {sup.run_dir}")
    before = next(p["pid"] for p in sup.processes() if p["name"] == name)
    proxy = sup.proxy()
    if next(p["statename"] for p in sup.processes() if p["name"] == name) == "RUNNING":
        proxy.stopProcess(name)
    proxy.startProcess(name)  # waits for supervisord's startsecs
    after = next(p["pid"] for p in sup.processes() if p["name"] == name)
    if name in launch.load_stack().services:
        from bus.liveliness import TokenWatch

        with connect(bus_settings(endpoint), "iqa_restart") as bus:
            watch = TokenWatch(bus, [name])
            down = watch.wait_all(RESTART_WAIT_S)
            watch.close()
        if down:
            fail(f"{name} restarted (pid {before} -> {after}) but its token is not up after {RESTART_WAIT_S:.0f} s: "
                 f"{launch.start_failure(sup.run_dir, name)}")
    typer.echo(f"{name} restarted (pid {before} -> {after})")
