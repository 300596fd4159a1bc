"""Launch the stack under supervisord from `compose/stack.yaml`: up, down, status."""

from __future__ import annotations

import os
import subprocess
import sys
import xmlrpc.client
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from bus.node import CANNOT_START
from bus.router_main import REFUSED
from bus.security import loopback_endpoint
from bus.settings import BusSettings

PROJECT_ROOT = Path(__file__).resolve().parent.parent
STACK_FILE = PROJECT_ROOT / "compose" / "stack.yaml"


class LaunchError(RuntimeError):
    """The stack could not be started, reached or stopped."""


class ProcessSpec(BaseModel):
    """One process of the stack file."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    module: str
    priority: int = 50
    publishes: tuple[str, ...] = ()
    subscribes: tuple[str, ...] = ()
    serves: tuple[str, ...] = ()
    calls: tuple[str, ...] = ()


class StackSpec(BaseModel):
    """The stack file: every process and its edges."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    format: str = Field(pattern=r"^memorial-iqa/stack$")
    version: int = Field(ge=1, le=1)
    processes: dict[str, ProcessSpec]

    @property
    def services(self) -> list[str]:
        """Processes that hold a liveliness token (all but the router)."""
        return [name for name in self.processes if name != "router"]


def load_stack(path: Path = STACK_FILE) -> StackSpec:
    """Read and validate a stack file."""
    try:
        return StackSpec.model_validate(yaml.safe_load(path.read_text()))
    except (OSError, yaml.YAMLError, ValidationError) as exc:
        raise LaunchError(f"stack file {path}: {exc}") from exc


def default_run_dir(endpoint: str) -> Path:
    """Where a stack's config, socket and logs live: one folder per router (listen) endpoint."""
    base = Path(os.environ.get("XDG_STATE_HOME", Path.home() / ".local" / "state"))
    return base / "memorial-iqa" / endpoint.replace("/", "_").replace(":", "_")


def _env_line(env: dict[str, str]) -> str:
    return ",".join(f'{k}="{v}"' for k, v in env.items())


def process_environments(settings: BusSettings, run_dir: Path) -> tuple[dict[str, str], dict[str, str]]:
    """The router's environment and the services' one: the router listens where asked (and on loopback), the
    services dial it on loopback, where their samples never drop. A secure stack passes the folder's path, never
    a secret."""
    base = {
        "IQA_BUS_DOMAIN": str(settings.domain),
        "IQA_BUS_ROBOT": settings.robot,
        "PYTHONUNBUFFERED": "1",
        # Buffers of 256 kB and more (images, and whatever huge message the bus lets in) are mapped and given
        # back when freed, instead of raising the heap for good (glibc's adaptive threshold would).
        "MALLOC_MMAP_THRESHOLD_": "262144",
        # One thread per native pool (OpenBLAS, OpenMP): six processes share the robot's cores, and an idle
        # pool's threads spin on the cores the others need (torch and kiss-icp set their own threads).
        "OPENBLAS_NUM_THREADS": "1",
        "OMP_NUM_THREADS": "1",
        "PYTHONPATH": str(PROJECT_ROOT),
        # The home's memory lives with the stack unless the environment says where.
        "IQA_MAPPING_MEMORY__STORE": os.environ.get("IQA_MAPPING_MEMORY__STORE", str(run_dir / "memory.sqlite")),
        # ... and so does the simulated home, which a restarted simulator comes back to.
        "IQA_SIM_BRIDGE_WORLD_FILE": os.environ.get("IQA_SIM_BRIDGE_WORLD_FILE", str(run_dir / "sim_world.json")),
        "IQA_MANIPULATION_DOOR_FILE": os.environ.get("IQA_MANIPULATION_DOOR_FILE", str(run_dir / "doors.json")),
    }
    if settings.secure_dir is not None:
        base["IQA_BUS_SECURE_DIR"] = str(Path(settings.secure_dir).resolve())
    router = {**base, "IQA_BUS_ENDPOINT": settings.endpoint, "IQA_BUS_INSECURE": str(settings.insecure).lower()}
    services = {**base, "IQA_BUS_ENDPOINT": loopback_endpoint(settings.endpoint)}
    return router, services


def supervisor_config(stack: StackSpec, settings: BusSettings, run_dir: Path) -> str:
    """The supervisord configuration that runs every process and restarts any that dies; a router that refuses
    its settings (exit 2) and a service that cannot start (exit 3) stay down: they would only fail again."""
    router_env, service_env = process_environments(settings, run_dir)
    lines = [
        "[unix_http_server]", f"file={run_dir / 'supervisor.sock'}", "chmod=0700", "",
        "[supervisord]", f"logfile={run_dir / 'supervisord.log'}", f"pidfile={run_dir / 'supervisord.pid'}",
        f"directory={PROJECT_ROOT}", "nodaemon=false", "", "[rpcinterface:supervisor]",
        "supervisor.rpcinterface_factory = supervisor.rpcinterface:make_main_rpcinterface", "",
        "[supervisorctl]", f"serverurl=unix://{run_dir / 'supervisor.sock'}", "",
    ]
    for name, proc in stack.processes.items():
        is_router = name == "router"
        # a router refused (exit 2) or a service that cannot start (exit 3) stays down; a crash restarts
        restart = ["autorestart=unexpected", f"exitcodes=0,{REFUSED if is_router else CANNOT_START}"]
        lines += [
            f"[program:{name}]",
            f"command={sys.executable} -m {proc.module}",
            f"directory={PROJECT_ROOT}",
            f"priority={proc.priority}",
            "autostart=true", *restart, "startsecs=1", "startretries=20",
            "stopsignal=TERM", "stopwaitsecs=10", "stopasgroup=true", "killasgroup=true",
            "redirect_stderr=true", f"stdout_logfile={run_dir / (name + '.log')}",
            "stdout_logfile_maxbytes=20MB", "stdout_logfile_backups=2",
            f"environment={_env_line(router_env if is_router else service_env)}", "",
        ]
    return "\n".join(lines)


@dataclass
class Supervisor:
    """A handle on a running supervisord (XML-RPC over its unix socket)."""

    run_dir: Path

    @property
    def socket(self) -> Path:
        """The unix socket of this supervisord."""
        return self.run_dir / "supervisor.sock"

    def proxy(self) -> Any:
        """An XML-RPC proxy to the supervisor interface."""
        from supervisor.xmlrpc import SupervisorTransport

        transport = SupervisorTransport(None, None, serverurl=f"unix://{self.socket}")
        return xmlrpc.client.ServerProxy("http://127.0.0.1", transport=transport).supervisor

    def running(self) -> bool:
        """Whether a supervisord answers on the socket."""
        if not self.socket.exists():
            return False
        try:
            return self.proxy().getState()["statename"] == "RUNNING"
        except (OSError, xmlrpc.client.Fault):
            return False

    def processes(self) -> list[dict[str, Any]]:
        """Supervisor's view of every process (name, statename, pid, description)."""
        return self.proxy().getAllProcessInfo()

    def ended(self) -> list[str]:
        """Processes that stopped for good (EXITED: could not start; FATAL: failed too often at start)."""
        return [p["name"] for p in self.processes() if p["statename"] in ("EXITED", "FATAL")]

    def shutdown(self) -> None:
        """Stop every process and supervisord itself."""
        self.proxy().shutdown()


def start(stack: StackSpec, settings: BusSettings, run_dir: Path) -> Supervisor:
    """Write the configuration and start supervisord (it daemonizes)."""
    sup = Supervisor(run_dir)
    if sup.running():
        raise LaunchError(f"a stack is already running from {run_dir} (stop it with `iqa down`)")
    run_dir.mkdir(mode=0o700, parents=True, exist_ok=True)
    conf = run_dir / "supervisord.conf"
    conf.write_text(supervisor_config(stack, settings, run_dir))
    result = subprocess.run(
        [sys.executable, "-m", "supervisor.supervisord", "-c", str(conf)],
        capture_output=True, text=True, check=False,
    )
    if result.returncode != 0:
        raise LaunchError(f"supervisord failed to start: {result.stderr.strip() or result.stdout.strip()}")
    return sup


def start_failure(run_dir: Path, name: str) -> str:
    """Why a process could not start: the last `cannot start:` (or ERROR) line of its log."""
    path = run_dir / f"{name}.log"
    lines = path.read_text(errors="replace").splitlines() if path.exists() else []
    for marker in ("cannot start:", " ERROR "):
        found = [line for line in lines if marker in line]
        if found:
            return found[-1].split(marker, 1)[1].strip() if marker == "cannot start:" else found[-1]
    return lines[-1] if lines else f"(no log at {path})"


def log_tail(run_dir: Path, name: str, lines: int = 15) -> str:
    """The last lines of a process's log."""
    path = run_dir / f"{name}.log"
    if not path.exists():
        return f"(no log at {path})"
    return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
