"""Sensor models on the batch ray caster: a 2D laser scanner and a pinhole RGB-D camera."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from math import pi, tan

import numpy as np

from services.sim_bridge.geometry import Solid
from services.sim_bridge.raycast import BatchRaycaster

DEFAULT_LIGHT_DIR = (0.35, 0.25, -0.9)  # direction the light travels, world frame (from above, oblique)
AMBIENT = 0.3
DIFFUSE = 0.7
FALLOFF = 0.02  # intensity factor 1 / (1 + FALLOFF * distance^2)
GAMMA = 2.2
BACKGROUND_RGB = (0, 0, 0)  # where nothing is hit within range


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


def simulate_scan(
    caster: BatchRaycaster,
    T_world_laser: np.ndarray,
    spec: LaserSpec = LaserSpec(),
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Ranges (float32) of one scan: +inf past range_max, -inf nearer than range_min; noise only if rng."""
    T = np.asarray(T_world_laser, dtype=np.float64)
    hits = caster.cast(T[:3, 3], laser_directions(spec) @ T[:3, :3].T, spec.range_max)
    r = hits.distance
    near = r < spec.range_min
    if rng is not None and spec.noise_std > 0:
        valid = np.isfinite(r) & ~near
        noisy = r[valid] + rng.normal(0.0, spec.noise_std, valid.sum())
        r = r.copy()
        r[valid] = np.clip(noisy, spec.range_min, spec.range_max)
    ranges = r.astype(np.float32)
    ranges[near] = -np.inf
    return ranges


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


def _solid_tables(solids: Sequence[Solid]) -> tuple[np.ndarray, np.ndarray]:
    """Display colors in 0..255 (S+1,3) and labels (S+1,) of the solids; the last row is for 'nothing'."""
    colors = np.array([s.color for s in solids] + [(0.0, 0.0, 0.0)], dtype=np.float64).reshape(-1, 3)
    colors[-1] = np.asarray(BACKGROUND_RGB) / 255.0
    labels = np.array([s.label for s in solids] + [0], dtype=np.uint16)
    return np.clip(colors, 0.0, 1.0) * 255.0, labels


def shading(normals: np.ndarray, distances: np.ndarray, light_dir: Sequence[float]) -> np.ndarray:
    """Gamma-encoded light intensity in 0..1: Lambertian ambient + diffuse with a small distance falloff."""
    to_light = -np.asarray(light_dir, dtype=np.float64)
    to_light /= np.linalg.norm(to_light)
    lambert = np.clip(normals @ to_light, 0.0, None)
    linear = (AMBIENT + DIFFUSE * lambert) / (1.0 + FALLOFF * np.square(distances))
    return linear ** (1.0 / GAMMA)


def render_rgbd(
    caster: BatchRaycaster,
    solids: Sequence[Solid] | None,
    T_world_optical: np.ndarray,
    spec: CameraSpec = CameraSpec(),
    light_dir: Sequence[float] = DEFAULT_LIGHT_DIR,
) -> CameraFrame:
    """Render color, z-depth and labels of the caster's solids (`solids` in caster order, None: its own)."""
    solids = caster.solids if solids is None else solids
    T = np.asarray(T_world_optical, dtype=np.float64)
    rays = camera_rays(spec).reshape(-1, 3)
    z = rays[:, 2]
    hits = caster.cast(T[:3, 3], rays @ T[:3, :3].T, spec.far / float(z.min()))
    depth = hits.distance * z
    valid = (hits.index >= 0) & (depth >= spec.near) & (depth <= spec.far)
    colors, labels = _solid_tables(solids)
    idx = np.where(valid, hits.index, len(solids))
    # display color x gamma-encoded intensity = gamma-encoded (linear color x linear intensity)
    intensity = np.where(valid, shading(hits.normal, np.where(valid, hits.distance, 0.0), light_dir), 1.0)
    color = (colors[idx] * intensity[:, None] + 0.5).astype(np.uint8)
    shape = (spec.height, spec.width)
    return CameraFrame(
        color=color.reshape(*shape, 3),
        depth=np.where(valid, depth, np.nan).astype(np.float32).reshape(shape),
        labels=labels[idx].reshape(shape),
    )
