"""Door approach searches kept on disk: a search takes up to a minute per home and is a pure function of the
scene, the clearance and the code that plans doors, so every process of a home (planner nodes, bench
workers, tests) can share one result. Entries are keyed by a hash of all three; a changed planner or
robot file gives new keys, never a stale pose."""

from __future__ import annotations

import hashlib
import json
import logging
import os
import tempfile
from functools import cache
from pathlib import Path

from world.versioned import source_digest

log = logging.getLogger(__name__)
ENV_DIR = "IQA_APPROACH_CACHE"  # folder of the store; "off" disables it
DEFAULT_DIR = Path.home() / ".cache" / "memorial-iqa" / "approach"
_ROOT = Path(__file__).resolve().parents[2]
SOURCES = (  # the code a search result depends on
    "services/manipulation/door_approach.py", "services/manipulation/door_plans.py",
    "services/manipulation/retreat.py", "services/manipulation/clearance.py",
    "services/manipulation/handle_grasps.py", "services/manipulation/trajectory.py",
    "services/manipulation/unreachable.py", "services/manipulation/ik.py", "services/manipulation/sequence.py",
    "world/robot.py", "world/scene.py", "services/planner/approach_store.py",
)

Entry = tuple[tuple[float, float, float] | None, float | None, str]  # pose, opening angle, why not


@cache
def code_version() -> str:
    """A hash of the sources that plan doors."""
    return source_digest(_ROOT, SOURCES)


def store_dir() -> Path | None:
    """Where entries live (None: the store is off)."""
    value = os.environ.get(ENV_DIR, "")
    if value.lower() == "off":
        return None
    return Path(value) if value else DEFAULT_DIR


def _path(scene_json: str, clearance: float, container: str) -> Path | None:
    root = store_dir()
    if root is None:
        return None
    key = hashlib.sha256(f"{code_version()}|{scene_json}|{clearance:.6f}|{container}".encode()).hexdigest()[:32]
    return root / f"{key}.json"


def load(scene_json: str, clearance: float, container: str) -> Entry | None:
    """A stored search result, or None if there is none (or it cannot be read)."""
    path = _path(scene_json, clearance, container)
    if path is None or not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
        pose = tuple(float(v) for v in data["pose"]) if data["pose"] is not None else None
        angle = float(data["angle"]) if data["angle"] is not None else None
        if pose is not None and len(pose) != 3:
            raise ValueError(f"pose of {len(pose)} values")
        return pose, angle, str(data["reason"])  # type: ignore[return-value]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        log.warning("ignoring the unreadable approach cache entry %s: %s", path, exc)
        return None


def save(scene_json: str, clearance: float, container: str, entry: Entry) -> None:
    """Store a search result (atomically: concurrent writers of one key write the same content)."""
    path = _path(scene_json, clearance, container)
    if path is None:
        return
    pose, angle, reason = entry
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile("w", dir=path.parent, suffix=".tmp", delete=False) as f:
            json.dump({"container": container, "pose": pose, "angle": angle, "reason": reason}, f)
        os.replace(f.name, path)
    except OSError as exc:
        log.warning("could not store the approach search in %s: %s", path, exc)
