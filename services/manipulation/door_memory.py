"""Which doors the arm left open, kept on disk so that a restarted manipulation service still knows them.

The file holds the sim time of the last change. A restarted service takes the doors back at its first /clock
if the simulation went on since (its time is not before that change); a clock behind it means the simulation
was reset or restarted since, and every door is closed again.
"""

from __future__ import annotations

import logging
import math
import threading
from pathlib import Path
from typing import Any

import numpy as np

from services.manipulation.sequence import DoorState
from world.files import read_json_bounded, write_json_atomic

log = logging.getLogger(__name__)

FORMAT = "memorial-iqa/doors"
VERSION = 1
MAX_BYTES = 1_000_000
MAX_DOORS = 64


class DoorFileError(ValueError):
    """A door file that cannot be read back, with the reason."""


def save_doors(path: Path, t: float, doors: dict[str, DoorState]) -> None:
    """Write the doors moved, as of sim time t."""
    write_json_atomic(path, {"format": FORMAT, "version": VERSION, "t": t, "doors": {
        name: {"angle": s.angle, "T_handle_tool": np.asarray(s.T_handle_tool, dtype=float).ravel().tolist()}
        for name, s in doors.items()}})


def _door_state(name: str, raw: Any) -> DoorState:
    T = np.asarray(raw["T_handle_tool"], dtype=float).reshape(4, 4)
    angle = float(raw["angle"])
    if not (math.isfinite(angle) and np.isfinite(T).all()):
        raise ValueError(f"door {name!r}: values not finite")
    return DoorState(angle, T)


def load_doors(path: Path) -> tuple[float, dict[str, DoorState]]:
    """The sim time and doors of a door file; DoorFileError naming the file and what is wrong."""
    try:
        doc = read_json_bounded(path, MAX_BYTES)
        if not isinstance(doc, dict) or doc.get("format") != FORMAT or doc.get("version") != VERSION:
            raise ValueError(f"not a {FORMAT} version {VERSION} document")
        t, raw = float(doc["t"]), doc["doors"]
        if not (math.isfinite(t) and t >= 0) or not isinstance(raw, dict) or len(raw) > MAX_DOORS:
            raise ValueError("bad time or door list")
        return t, {str(name): _door_state(str(name), d) for name, d in raw.items()}
    except (OSError, KeyError, TypeError, ValueError) as exc:
        raise DoorFileError(f"door file {path}: {exc}") from None


class DoorMemory:
    """The doors the arm moved (the dict the door primitives update), backed by a file if one is given."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self.doors: dict[str, DoorState] = {}
        self._recalled: tuple[float, dict[str, DoorState]] | None = None
        self._lock = threading.Lock()
        if path is not None and path.exists():
            try:
                self._recalled = load_doors(path)
            except DoorFileError as exc:
                log.warning("%s; every door is taken for closed", exc)

    def on_clock(self, t: float) -> None:
        """At the first /clock after a restart: take the recalled doors back, or drop them if time went back."""
        with self._lock:
            if self._recalled is None:
                return
            changed, doors = self._recalled
            self._recalled = None
            if t + 1e-6 >= changed:
                self.doors.update(doors)
                if doors:
                    log.info("doors left open before the restart: %s", ", ".join(
                        f"{n} at {math.degrees(s.angle):.0f}°" for n, s in sorted(doors.items())))
            else:
                log.info("the simulation went back to %.2f s since the doors were kept (%.2f s): all closed", t,
                         changed)

    def forget(self, t: float) -> None:
        """Every door closed (a new task at the dock)."""
        with self._lock:
            self._recalled = None
            self.doors.clear()
        self.keep(t)

    def keep(self, t: float) -> None:
        """Write the doors as of sim time t (a failure to write is logged: the doors are still known here)."""
        if self.path is None:
            return
        try:
            save_doors(self.path, t, self.doors)
        except OSError as exc:
            log.warning("cannot keep the doors in %s: %s", self.path, exc)
