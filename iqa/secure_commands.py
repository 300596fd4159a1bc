"""`iqa secure init` and `iqa secure rotate`: the credentials of secure remote access."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from bus.credentials import SecureDir
from iqa.exits import fail
from schemas.registry import Role

secure_app = typer.Typer(help="Credentials for secure remote access: a CA, certificates and passwords per role.",
                         no_args_is_help=True)

HostOpt = Annotated[list[str] | None, typer.Option("--host", help="a host name or IP address remote clients dial "
                                                   "(repeatable; localhost, 127.0.0.1 and ::1 are always named)")]
DaysOpt = Annotated[int, typer.Option(min=1, max=3650, help="days the certificates are valid")]


def _print(made: list, root: Path) -> None:
    """What was written (paths, modes, what each is), and what to do next; never a secret."""
    for item in made:
        typer.echo(item.line())
    folder = SecureDir(root)
    typer.echo(f"\nStart the stack with: iqa up --secure {root} --endpoint tls/HOST:PORT\n"
               f"Give a remote user one role's folder (e.g. {folder.role(Role.VIEWER).folder}); "
               f"never copy {folder.ca_key}.")


@secure_app.command("init")
def init(
    folder: Annotated[Path, typer.Argument(help="folder to create (0700)")],
    host: HostOpt = None,
    days: DaysOpt = 365,
    force: Annotated[bool, typer.Option(help="replace existing credentials (every client needs its new folder)")
                     ] = False,
) -> None:
    """Make a CA, the router's certificate, and a certificate, key and password for each role."""
    from iqa.secure import SecureInitError
    from iqa.secure import init as make

    try:
        made = make(folder.resolve(), host or [], days=days, force=force)
    except (SecureInitError, OSError) as exc:
        fail(str(exc), code=2)
    _print(made, folder.resolve())


@secure_app.command("rotate")
def rotate(
    folder: Annotated[Path, typer.Argument(help="a folder made by `iqa secure init`")],
    targets: Annotated[list[str], typer.Argument(help="robot, operator, viewer or router")],
    host: HostOpt = None,
    days: DaysOpt = 365,
) -> None:
    """New key, certificate and password for some roles (or the router's certificate), from the same CA;
    restart the stack afterwards (`iqa down`, `iqa up --secure`) so that the router reads them."""
    from iqa.secure import SecureInitError
    from iqa.secure import rotate as renew

    try:
        made = renew(folder.resolve(), targets, host, days=days)
    except (SecureInitError, OSError) as exc:
        fail(str(exc), code=2)
    _print(made, folder.resolve())
