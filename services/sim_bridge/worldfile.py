"""The simulated home kept on disk: the last scene and arrangement loaded, so that a restarted simulator comes
back to the same home (its robot at the dock and its time at 0, as after a reset)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from world.arrangement import Arrangement, arrangement_from_dict, arrangement_to_dict
from world.files import read_json_bounded, write_json_atomic
from world.scene import Scene, scene_from_dict, scene_yaml

FORMAT = "memorial-iqa/sim-world"
VERSION = 1
MAX_BYTES = 4_000_000  # a scene and an arrangement are far smaller; a larger file is not ours


class WorldFileError(ValueError):
    """A world file that cannot be read back, with the reason."""


def save_world(path: Path, scene: Scene, arrangement: Arrangement | None) -> None:
    """Write the home atomically (a temporary file renamed over the old one), readable by its owner only."""
    write_json_atomic(path, {"format": FORMAT, "version": VERSION, "scene_yaml": scene_yaml(scene),
                             "arrangement": arrangement_to_dict(arrangement) if arrangement is not None else None})


def load_world(path: Path) -> tuple[Scene, Arrangement | None]:
    """The scene and arrangement of a world file; WorldFileError naming the file and what is wrong."""
    try:
        doc: Any = read_json_bounded(path, MAX_BYTES)
    except (OSError, ValueError) as exc:
        raise WorldFileError(f"world file {path}: {exc}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT or doc.get("version") != VERSION:
        raise WorldFileError(f"world file {path}: not a {FORMAT} version {VERSION} document")
    try:
        scene = scene_from_dict(yaml.safe_load(doc["scene_yaml"]), str(path))
        raw = doc["arrangement"]
        arrangement = arrangement_from_dict(raw, str(path)) if raw is not None else None
    except (KeyError, TypeError, ValueError, yaml.YAMLError) as exc:
        raise WorldFileError(f"world file {path}: {exc}") from None
    if arrangement is not None and arrangement.scene_name != scene.name:
        raise WorldFileError(f"world file {path}: arrangement is for scene {arrangement.scene_name!r}, not "
                             f"{scene.name!r}")
    return scene, arrangement
