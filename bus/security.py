"""Who may reach the bus: endpoint exposure, and the TLS, password and access-control parts of a Zenoh config.

A router listening beyond loopback must be secure (mutual TLS, a password per role, access control) unless
`insecure` is set, and then it says so loudly at every start.
"""

from __future__ import annotations

import ipaddress
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bus.acl import access_control
from bus.credentials import SecureDir, require_file
from schemas.registry import Role

_ENDPOINT_RE = re.compile(r"^(?P<proto>[a-z]+)/(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):(?P<port>\d{1,5})(?:#.*)?$")
WILDCARDS = {"0.0.0.0": "127.0.0.1", "[::]": "[::1]"}


class SecurityError(ValueError):
    """An endpoint or security setting that would expose the robot, or that cannot work."""


@dataclass(frozen=True)
class Endpoint:
    """A Zenoh locator `proto/host:port`."""

    proto: str
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.proto}/{self.host}:{self.port}"

    @property
    def loopback(self) -> bool:
        """Whether only this machine can reach it."""
        if self.host == "localhost":
            return True
        try:
            return ipaddress.ip_address(self.host.strip("[]")).is_loopback
        except ValueError:
            return False  # a host name other than localhost may resolve anywhere


def parse_endpoint(text: str) -> Endpoint:
    """Parse `tcp/HOST:PORT` or `tls/HOST:PORT` (IPv6 in brackets); a clear error otherwise."""
    m = _ENDPOINT_RE.match(text.strip())
    if m is None or not 0 < int(m["port"]) < 65536:
        raise SecurityError(f"endpoint {text!r} is not PROTO/HOST:PORT, e.g. tcp/127.0.0.1:7447 or tls/0.0.0.0:7447")
    if m["proto"] not in ("tcp", "tls"):
        raise SecurityError(f"endpoint {text!r}: protocol must be tcp or tls")
    return Endpoint(m["proto"], m["host"], int(m["port"]))


def local_endpoint(listen: str) -> str:
    """Where processes on the router's machine connect: a wildcard listen address becomes loopback."""
    ep = parse_endpoint(listen)
    return str(Endpoint(ep.proto, WILDCARDS.get(ep.host, ep.host), ep.port))


def loopback_endpoint(listen: str) -> str:
    """Where the stack's own processes dial their router: loopback, whatever address it also listens on, so
    their samples stay on the lossless interface (`BusSettings.lossless_interfaces`)."""
    ep = parse_endpoint(listen)
    if ep.loopback:
        return str(ep)
    return str(Endpoint(ep.proto, "[::1]" if ep.host.startswith("[") else "127.0.0.1", ep.port))


def router_listeners(listen: str) -> list[str]:
    """The router's listen endpoints: `listen`, and beside a specific address its loopback twin (a wildcard
    address covers loopback already)."""
    ep = parse_endpoint(listen)
    if ep.loopback or ep.host in WILDCARDS:
        return [str(ep)]
    return [str(ep), loopback_endpoint(listen)]


def exposure_error(endpoint: str, secure: bool, insecure: bool) -> str | None:
    """Why listening on `endpoint` is refused, or None when it is allowed."""
    ep = parse_endpoint(endpoint)
    if secure and ep.proto != "tls":
        return f"--secure needs a tls/ endpoint, got {endpoint}"
    if not secure and ep.proto == "tls":
        return f"a tls/ endpoint needs --secure DIR (make DIR with `iqa secure init DIR --host HOST`), got {endpoint}"
    if secure or ep.loopback or insecure:
        return None
    host = "ADDRESS" if ep.host in WILDCARDS else ep.host
    return (f"refusing to listen on {endpoint} without security: anyone who reaches it could reset the simulation, "
            f"ask questions, write the home's memory and forge scans. Make credentials with "
            f"`iqa secure init DIR --host {host}` and start with `iqa up --secure DIR --endpoint "
            f"tls/{ep.host}:{ep.port}`, or pass --insecure to accept an open, unauthenticated bus")


def insecure_warning(endpoint: str, secure: bool) -> str | None:
    """The warning for an open listener beyond loopback, or None."""
    ep = parse_endpoint(endpoint)
    if secure or ep.loopback:
        return None
    return (f"INSECURE: the bus listens on {endpoint} in plain TCP with no authentication and no access "
            f"control; anyone who reaches it has full control of the robot (see docs/security.md)")


def router_security(secure_dir: Path, domain: int, robot: str) -> dict[str, Any]:
    """Config sections of a secure router: TLS listener demanding client certificates, passwords, access control."""
    folder = SecureDir(secure_dir)
    files = folder.router.checked()
    require_file(folder.ca_cert)
    return {
        "transport/link/tls": {"listen_certificate": str(files.cert), "listen_private_key": str(files.key),
                               "root_ca_certificate": str(folder.ca_cert), "enable_mtls": True},
        "transport/auth/usrpwd": {"dictionary_file": str(files.users)},
        "access_control": access_control(domain, robot),
    }


def client_security(secure_dir: Path, role: Role) -> dict[str, Any]:
    """Config sections of a secure client: the CA, the role's certificate (mutual TLS) and its password."""
    files = SecureDir(secure_dir).role(role).checked()
    return {
        "transport/link/tls": {"root_ca_certificate": str(files.ca_cert), "enable_mtls": True,
                               "connect_certificate": str(files.cert), "connect_private_key": str(files.key)},
        "transport/auth/usrpwd": {"user": role.value, "password": files.read_password()},
    }


def apply(cfg: Any, sections: dict[str, Any]) -> None:
    """Insert config sections into a zenoh.Config."""
    for key, value in sections.items():
        cfg.insert_json5(key, json.dumps(value))
