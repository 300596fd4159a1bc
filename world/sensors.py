"""Sensor specs and their geometry: a planar laser scanner and a pinhole RGB-D camera (no ray casting)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from math import pi, tan

import numpy as np


@dataclass(frozen=True)
class LaserSpec:
    """A planar laser range finder, ROS LaserScan conventions (angles about +z from +x)."""

    num_rays: int = 1440
    angle_min: float = -3 * pi / 4
    angle_max: float = 3 * pi / 4
    range_min: float = 0.05
    range_max: float = 10.0
    noise_std: float = 0.005
    rate_hz: float = 10.0

    @property
    def angle_increment(self) -> float:
        """Angle between consecutive rays: (angle_max - angle_min) / (num_rays - 1)."""
        return (self.angle_max - self.angle_min) / max(self.num_rays - 1, 1)


@dataclass(frozen=True)
class CameraSpec:
    """A pinhole RGB-D camera; its optical frame has z forward, x right, y down."""

    width: int = 160
    height: int = 120
    hfov_deg: float = 70.0
    near: float = 0.05
    far: float = 8.0
    rate_hz: float = 5.0


@dataclass(frozen=True)
class CameraFrame:
    """One RGB-D frame: RGB color, z-depth in metres (NaN if none) and per-pixel solid labels (0 if none)."""

    color: np.ndarray  # (H,W,3) uint8
    depth: np.ndarray  # (H,W) float32
    labels: np.ndarray  # (H,W) uint16


def _frozen(a: np.ndarray) -> np.ndarray:
    """The array, made read-only (it is shared through a cache)."""
    a.flags.writeable = False
    return a


@cache
def laser_angles(spec: LaserSpec) -> np.ndarray:
    """Beam angles, angle_min + i * angle_increment for i in 0..num_rays-1."""
    return _frozen(spec.angle_min + np.arange(spec.num_rays) * spec.angle_increment)


@cache
def laser_directions(spec: LaserSpec) -> np.ndarray:
    """(N,3) unit beam directions in the laser frame (the xy plane)."""
    a = laser_angles(spec)
    return _frozen(np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1))


def scan_to_points(ranges: np.ndarray, spec: LaserSpec = LaserSpec()) -> np.ndarray:
    """(M,3) points in the laser frame of the finite ranges of a scan."""
    r = np.asarray(ranges, dtype=np.float64)
    ok = np.isfinite(r)
    return laser_directions(spec)[ok] * r[ok, None]


def intrinsics(spec: CameraSpec = CameraSpec()) -> np.ndarray:
    """3x3 pinhole matrix K: fx = fy from the horizontal field of view, principal point at the centre."""
    f = (spec.width / 2.0) / tan(np.radians(spec.hfov_deg) / 2.0)
    return np.array([[f, 0.0, (spec.width - 1) / 2.0], [0.0, f, (spec.height - 1) / 2.0], [0.0, 0.0, 1.0]])


@cache
def camera_rays(spec: CameraSpec = CameraSpec()) -> np.ndarray:
    """(H,W,3) unit ray directions of the pixel centres in the optical frame."""
    K = intrinsics(spec)
    u, v = np.meshgrid(np.arange(spec.width, dtype=np.float64), np.arange(spec.height, dtype=np.float64))
    d = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)
    return _frozen(d / np.linalg.norm(d, axis=-1, keepdims=True))
