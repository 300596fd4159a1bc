"""What the planner knows during a task: this task's evidence (tracks, coverage) and the memory prior."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.mapping.grid import GridSpec
from services.mapping.semantic import ObjectTrack, SemanticMapSettings, confirmed_tracks, contained_in


@dataclass(frozen=True)
class Recollection:
    """The memorial map a task starts from and how many finished tasks it folds in."""

    probs: np.ndarray  # (H, W, C) M*
    tasks: int


@dataclass(frozen=True)
class Observation:
    """The live semantic map's evidence after the last primitive (mapping's barrier passed)."""

    spec: GridSpec
    coverage: np.ndarray  # (H, W) bool: seen this task
    probs: np.ndarray  # (H, W, C) live map
    tracks: tuple[ObjectTrack, ...]
    settings: SemanticMapSettings = SemanticMapSettings()

    def confirmed(self, cls_id: int) -> list[ObjectTrack]:
        """Tracks of a class that count (as the semantic map counts them)."""
        return confirmed_tracks(self.tracks, cls_id, self.settings)

    def count(self, cls_id: int) -> int:
        """Distinct 3D instances of a class seen this task."""
        return len(self.confirmed(cls_id))

    def contained_in(self, obj_cls: int, container_cls: int) -> bool | None:
        """Whether an object of a class was seen in a receptacle of a class (None: not looked into)."""
        recs = [t for t in self.tracks if t.cls_id == container_cls]
        return contained_in(self.confirmed(obj_cls), recs, self.settings)
