"""Starting the real stack for tests: `iqa up` on a private loopback port, `iqa down` afterwards."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
IQA = [sys.executable, "-m", "iqa.cli"]


def iqa(*args: str, timeout: float = 120, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """Run an `iqa` command in its own process."""
    return subprocess.run([*IQA, *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT, check=False,
                          env={**os.environ, **(env or {})})


@contextmanager
def running_stack(endpoint: str, run_dir: Path, env: dict[str, str] | None = None) -> Iterator[tuple[str, Path]]:
    """The whole stack under supervisord; raises with the logs if it does not come up."""
    up = iqa("up", "--endpoint", endpoint, "--run-dir", str(run_dir), env=env)
    if up.returncode != 0:
        iqa("down", "--endpoint", endpoint, "--run-dir", str(run_dir))
        raise RuntimeError(up.stdout + up.stderr)
    try:
        yield endpoint, run_dir
    finally:
        iqa("down", "--endpoint", endpoint, "--run-dir", str(run_dir))


def status(endpoint: str, run_dir: Path) -> dict[str, dict]:
    """`iqa status --json` by process name."""
    out = iqa("status", "--endpoint", endpoint, "--run-dir", str(run_dir), "--json")
    if out.returncode != 0:
        raise RuntimeError(out.stderr)
    return {row["name"]: row for row in json.loads(out.stdout)}


RERUN = Path(sys.executable).parent / "rerun"


def rrd_contents(path: Path) -> tuple[set[str], dict[str, int]]:
    """A recording's entity paths and its timelines with their chunk counts (`rerun rrd stats`)."""
    out = subprocess.run([str(RERUN), "rrd", "stats", str(path)], capture_output=True, text=True, timeout=300,
                         check=True).stdout
    entities, timelines, section = set(), {}, ""
    for line in out.splitlines():
        if line.startswith("Num chunks per "):
            section = line.removeprefix("Num chunks per ").strip()
        elif ": " in line and section in ("entity", "index"):
            name, count = line.rsplit(": ", 1)
            if section == "entity":
                entities.add(name.strip())
            else:
                timelines[name.strip()] = int(re.sub(r"\D", "", count))  # digits grouped by thin spaces
    return entities, timelines
