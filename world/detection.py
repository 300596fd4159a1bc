"""Detections: the camera images a detector reads, the detector interface, and what it reports of a frame."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Detection:
    """One detected object or receptacle: class, score, pixel box and its 3D evidence in the map frame.

    The 3D box is `position` +- `extent` / 2, map-axis-aligned. For an object, `position` is its
    center estimated from the visible surface and `extent` the size of the visible points (a
    percentile range per axis); for a receptacle, the box is that of the visible points (the map
    joins partial views). `instance_hint` is an instance identity only the oracle knows; the maps do
    not rely on it.
    """

    cls_id: int
    score: float
    box: tuple[int, int, int, int]  # u0, v0, u1, v1 in pixels, inclusive-exclusive
    position: Vec3
    extent: Vec3
    n_points: int
    instance_hint: int | None = None

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper corners of the 3D box (map frame)."""
        c = np.asarray(self.position, dtype=float)
        half = np.asarray(self.extent, dtype=float) / 2.0
        return c - half, c + half


@dataclass(frozen=True)
class Detections:
    """All detections of one camera frame, with its stamp and the camera pose T_map_optical."""

    stamp: float
    frame_id: str = "map"
    camera_pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    items: tuple[Detection, ...] = ()


@dataclass(frozen=True)
class CameraImages:
    """One camera frame's images: color (H,W,3) uint8, z-depth (H,W) metres, instance labels (H,W) or None."""

    color: np.ndarray | None
    depth: np.ndarray
    labels: np.ndarray | None = None


class Detector(Protocol):
    """Anything that turns a camera frame into detections in the map frame."""

    name: str
    images: frozenset[str]  # which of "color", "depth", "labels" it reads

    def detect(self, frame: CameraImages, K: np.ndarray, T_map_optical: np.ndarray) -> list[Detection]:
        """Detections of one frame."""
        ...
