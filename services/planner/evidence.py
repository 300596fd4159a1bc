"""What the planner knows during a task: this task's evidence (tracks, coverage) and the memory prior."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from services.mapping.semantic import ObjectTrack, SemanticMapSettings
from world.boxes import point_box_distance
from world.grid import GridSpec
from world.scene import Receptacle

BELOW_SUPPORT = 0.05  # m: an object's measured bottom this far below a receptacle's support surface still is on it


@dataclass(frozen=True)
class Recollection:
    """The memorial map a task starts from and how many finished tasks it folds in."""

    probs: np.ndarray  # (H, W, C) M*
    tasks: int


@dataclass(frozen=True)
class Observation:
    """The live semantic map's evidence after the last primitive (mapping's barrier passed): its coverage,
    probabilities and the object instances that count by the map's own confirmation rule (so that the
    planner counts as the map does, whatever the mapping's settings)."""

    spec: GridSpec
    coverage: np.ndarray  # (H, W) bool: seen this task
    probs: np.ndarray  # (H, W, C) live map
    tracks: tuple[ObjectTrack, ...]  # confirmed tracks (`services.mapping.semantic.confirmed_tracks`)
    containment_margin: float = SemanticMapSettings.xy_margin  # m: slack on a receptacle's footprint

    def confirmed(self, cls_id: int) -> list[ObjectTrack]:
        """Tracks of a class that count."""
        return [t for t in self.tracks if t.cls_id == cls_id]

    def count(self, cls_id: int) -> int:
        """Distinct 3D instances of a class seen this task."""
        return len(self.confirmed(cls_id))

    def contained_in(self, obj_cls: int, regions: Sequence[Receptacle]) -> bool:
        """Whether a confirmed object of a class stands in one of the layout's receptacle regions (the
        robot knows where its home's receptacles are: judged against their known boxes, not against
        receptacle tracks, which merge a sink with the cabinet under it)."""
        return any(stands_in(t, r, self.containment_margin) for t in self.confirmed(obj_cls) for r in regions)


def stands_in(track: ObjectTrack, region: Receptacle, margin: float) -> bool:
    """Whether a track's bottom center lies in a receptacle's region: over its footprint (with margin),
    between its support surface and its top."""
    bottom, top = region.z_range()
    footprint = point_box_distance((track.position[0], track.position[1]), region.center, region.size, region.yaw)
    return footprint <= margin and bottom - BELOW_SUPPORT <= float(track.bounds()[0][2]) <= top


def objects_in(obs: Observation, receptacles: Sequence[Receptacle]) -> dict[str, list[int]]:
    """Per receptacle, the classes of the confirmed objects standing in it (what a task found there)."""
    return {r.name: sorted({t.cls_id for t in obs.tracks if not t.is_receptacle
                            and stands_in(t, r, obs.containment_margin)}) for r in receptacles}
