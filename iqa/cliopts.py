"""Options and bus helpers shared by the `iqa` commands that join the bus."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from bus.security import SecurityError, local_endpoint
from bus.settings import BusSettings
from iqa.exits import fail
from schemas import registry
from schemas.registry import Role

if TYPE_CHECKING:
    from bus.session import Bus

EndpointOpt = Annotated[str, typer.Option("--endpoint", "--connect", help="router endpoint")]
RunDirOpt = Annotated[Path | None, typer.Option(help="folder of the stack's config, socket and logs")]
RobotOpt = Annotated[str, typer.Option(help="robot namespace")]
SecureOpt = Annotated[Path | None, typer.Option("--secure", help="secure folder (`iqa secure init`): join over "
                                               "mutual TLS with the role's certificate and password")]
TopicArg = Annotated[str, typer.Argument(help="topic name under the robot namespace, e.g. scan_front")]
RoleOpt = Annotated[Role | None, typer.Option("--role", help="whose credentials to use from --secure (default: "
                                              "viewer, the least; robot without --secure)")]


def bus_settings(endpoint: str, robot: str = "robot0", secure: Path | None = None,
                 role: Role | None = None) -> BusSettings:
    """Bus settings of a client from the command line (the environment fills the rest); a wildcard listen
    address is dialled on loopback."""
    try:
        dial = local_endpoint(endpoint)
    except SecurityError as exc:
        fail(str(exc), code=2)
    if secure is None and role not in (None, Role.ROBOT):
        fail(f"--role {role.value} needs --secure DIR (the folder with that role's credentials)", code=2)
    return BusSettings(endpoint=dial, robot=robot, secure_dir=secure.resolve() if secure else None,
                       role=role or (Role.VIEWER if secure else Role.ROBOT))


def connect(settings: BusSettings, process: str) -> Bus:
    """Open the bus, or exit with why not (bad credentials, no router, refused)."""
    from bus.session import Bus, BusError

    try:
        return Bus(settings, process)
    except BusError as exc:
        fail(str(exc))


def known_topic(name: str) -> registry.Topic:
    """The registry topic of that name, or exit naming the known ones."""
    try:
        return registry.topic(name)
    except KeyError as exc:
        fail(str(exc.args[0]))


def readable_topic(name: str, settings: BusSettings) -> registry.Topic:
    """The registry topic of that name if the settings' role may read it, or exit saying who may."""
    spec = known_topic(name)
    if settings.role not in spec.readers:
        fail(f"the {settings.role.value} role may not read {spec.name}; its readers: "
             f"{', '.join(sorted(r.value for r in spec.readers))}", code=2)
    return spec
