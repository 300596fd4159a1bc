"""The robot's knowledge of its home's static layout: where receptacles are and where to look from.

The floor plan (walls, furniture, containers and their doors) is known to a robot that lives in the
home; objects are not: they are only ever known from this task's camera and from memory.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import ndimage

from iqa.vocabulary import OPENABLE_RECEPTACLES, class_id
from services.mapping.grid import GridSpec
from services.sim_bridge.kitchen import ROBOT_RADIUS
from services.sim_bridge.scene import Receptacle, Scene, box_corners_xy

log = logging.getLogger(__name__)
FREE_RESOLUTION = 0.05
VIEW_DISTANCES = (0.95, 1.05, 1.15, 0.85, 1.3, 0.75, 1.5)  # base center to the region's front edge (m)
VIEW_SIDES = (0.0, 0.15, -0.15, 0.3, -0.3, 0.45, -0.45, 0.6, -0.6)
HIGH_SURFACE = 1.0  # regions above this are looked at straight ahead, below it from above


@dataclass(frozen=True)
class Viewpoint:
    """Where the base stands (x, y, yaw) and how the camera points to see one receptacle."""

    receptacle: str
    kind: str
    pose: tuple[float, float, float]
    scan: str
    openable: bool
    container: str | None


def _inflate(obstacle: np.ndarray, radius: float, resolution: float) -> np.ndarray:
    """Obstacle cells grown by a radius (Euclidean distance transform)."""
    return ndimage.distance_transform_edt(~obstacle) * resolution <= radius


class HomeLayout:
    """Static free space and one viewpoint per receptacle, from the home's scene file."""

    def __init__(self, scene: Scene, clearance: float = ROBOT_RADIUS + 0.05) -> None:
        self.scene = scene
        self.clearance = clearance
        r = scene.room
        self.spec = GridSpec.covering(0.0, 0.0, r.size_x, r.size_y, FREE_RESOLUTION)
        self._approach: dict[tuple[str, float], tuple[float, float, float] | None] = {}
        self.unseeable: dict[str, str] = {}
        self.unreachable: dict[str, str] = {}

    @cached_property
    def obstacles(self) -> np.ndarray:
        """(H, W) cells under furniture and containers (walls are the grid's edge)."""
        xs, ys = self.spec.centers()
        occ = np.zeros(self.spec.shape, dtype=bool)
        for body in (*self.scene.furniture, *self.scene.containers):
            c, s = math.cos(body.yaw), math.sin(body.yaw)
            dx, dy = xs - body.center[0], ys - body.center[1]
            lx, ly = c * dx + s * dy, -s * dx + c * dy
            occ |= (np.abs(lx) <= body.size[0] / 2) & (np.abs(ly) <= body.size[1] / 2)
        occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
        return occ

    @cached_property
    def free(self) -> np.ndarray:
        """(H, W) cells where the base center may be."""
        return ~_inflate(self.obstacles, self.clearance, self.spec.resolution)

    def is_free(self, x: float, y: float) -> bool:
        """Whether a base center position is in free space."""
        r, c, inside = self.spec.cells_of(np.array([[x, y]]))
        return bool(inside[0] and self.free[r[0], c[0]])

    def viewpoint(self, rec: Receptacle) -> Viewpoint:
        """A free base pose facing a receptacle's front, and the scan that sees its region."""
        fx, fy = rec.front_xy()
        nx, ny = math.cos(rec.yaw), math.sin(rec.yaw)
        for d in VIEW_DISTANCES:
            for side in VIEW_SIDES:
                x, y = fx + d * nx - side * ny, fy + d * ny + side * nx
                if self.is_free(x, y):
                    yaw = math.atan2(rec.center[1] - y, rec.center[0] - x)
                    scan = "forward" if rec.bottom > HIGH_SURFACE or rec.kind in ("microwave",) else "down"
                    if rec.kind == "fridge":
                        scan = "forward"
                    return Viewpoint(rec.name, rec.kind, (x, y, yaw), scan, rec.kind in OPENABLE_RECEPTACLES,
                                     rec.container)
        raise ValueError(f"no free viewpoint in front of {rec.name!r} (kind {rec.kind})")

    @cached_property
    def viewpoints(self) -> dict[str, Viewpoint]:
        """One viewpoint per receptacle that has one, by receptacle name (the others are logged and skipped)."""
        out = {}
        for rec in self.scene.receptacles:
            try:
                out[rec.name] = self.viewpoint(rec)
            except ValueError as exc:
                self.unseeable[rec.name] = str(exc)
                log.warning("%s: the robot cannot look at it", exc)
        return out

    def receptacle_cells(self, name: str, spec: GridSpec) -> np.ndarray:
        """(H, W) cells of a grid under a receptacle's region (at least its center cell)."""
        rec = self.scene.receptacle(name)
        xs, ys = spec.centers()
        corners = box_corners_xy(rec.center, rec.size, rec.yaw)
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        cells = (xs >= lo[0]) & (xs <= hi[0]) & (ys >= lo[1]) & (ys <= hi[1])
        r, c, inside = spec.cells_of(np.array([rec.center[:2]]))
        if inside[0]:
            cells[r[0], c[0]] = True
        return cells

    def approach_pose(self, container: str, angle: float) -> tuple[float, float, float] | None:
        """Where the base stands to open a container's door to `angle`, or at least to a fallback angle (None: none)."""
        from services.manipulation.primitives import Unreachable, door_approach_pose
        from services.manipulation.sequence import FALLBACK_ANGLES
        from services.sim_bridge.scene import door_hinge

        key = (container, round(angle, 4))
        if key not in self._approach:
            try:
                hinge = door_hinge(self.scene.container(container))
                self._approach[key] = door_approach_pose(hinge, angle, self.scene, free=self.is_free,
                                                         fallback_angles=FALLBACK_ANGLES)
            except Unreachable as exc:
                self._approach[key] = None
                self.unreachable[container] = str(exc)
        return self._approach[key]

    def approach_cache(self) -> dict[tuple[str, float], tuple[tuple[float, float, float] | None, str]]:
        """The door approach poses searched so far (None: no pose opens it) with the reason of each failure."""
        return {key: (pose, self.unreachable.get(key[0], "")) for key, pose in self._approach.items()}

    def seed_approach(self, cache: dict[tuple[str, float], tuple[tuple[float, float, float] | None, str]]) -> None:
        """Take approach poses searched by another layout of the same home (the search is a pure function)."""
        for key, (pose, reason) in cache.items():
            self._approach.setdefault(key, pose)
            if pose is None and reason:
                self.unreachable.setdefault(key[0], reason)

    def receptacles_of(self, kind: str) -> list[str]:
        """Names of the receptacles of one kind (e.g. several cabinets)."""
        return [r.name for r in self.scene.receptacles if r.kind == kind]

    def class_of(self, name: str) -> int:
        """Class id of a receptacle's kind."""
        return class_id(self.scene.receptacle(name).kind)
