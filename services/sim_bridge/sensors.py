"""Sensor models on the batch ray caster: a 2D laser scanner and a pinhole RGB-D camera."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from services.sim_bridge.raycast import BatchRaycaster
from world.geometry import Solid
from world.sensors import CameraFrame, CameraSpec, LaserSpec, camera_rays, laser_directions

DEFAULT_LIGHT_DIR = (0.35, 0.25, -0.9)  # direction the light travels, world frame (from above, oblique)
AMBIENT = 0.3
DIFFUSE = 0.7
FALLOFF = 0.02  # intensity factor 1 / (1 + FALLOFF * distance^2)
GAMMA = 2.2
BACKGROUND_RGB = (0, 0, 0)  # where nothing is hit within range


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
