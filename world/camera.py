"""Camera geometry shared by the detectors and the maps: depth images back-projected to the map frame.

Pixel-count thresholds (smallest detection, a cell's depth points, a track's span in view) are set
for a 160x120 frame and scale with the camera's resolution, so that a finer camera sees the same
things by the same rules.
"""

from __future__ import annotations

import functools
import math

import numpy as np

REFERENCE_SHAPE = (120, 160)  # (rows, columns) of the frame pixel-count thresholds are set for


def pixel_scale(shape: tuple[int, ...]) -> float:
    """Pixels of a frame of `shape` per pixel of the 160x120 reference frame."""
    return shape[0] * shape[1] / (REFERENCE_SHAPE[0] * REFERENCE_SHAPE[1])


def scaled_pixels(count: float, shape: tuple[int, ...]) -> int:
    """A pixel-count threshold set for the reference frame, for a frame of `shape` (at least 1)."""
    return max(1, round(count * pixel_scale(shape)))


def reference_stride(shape: tuple[int, ...]) -> int:
    """Every how many rows and columns a frame of `shape` is sampled at the reference frame's density."""
    return max(1, round(math.sqrt(pixel_scale(shape))))


def pixel_rays(shape: tuple[int, int], K: np.ndarray) -> np.ndarray:
    """(H,W,3) optical-frame rays with z = 1 through every pixel centre (x right, y down, z forward); read-only."""
    return _rays(int(shape[0]), int(shape[1]), float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))


@functools.lru_cache(maxsize=8)
def _rays(h: int, w: int, fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """The rays of one camera, computed once (a camera's frames all share them)."""
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    rays = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones_like(u)], axis=-1)
    rays.flags.writeable = False
    return rays


def pixel_points(depth: np.ndarray, K: np.ndarray, T_map_optical: np.ndarray) -> np.ndarray:
    """(H,W,3) map points of every pixel of a z-depth image; NaN where the depth is invalid."""
    d = np.asarray(depth, dtype=np.float64)
    d = np.where(np.isfinite(d) & (d > 0), d, np.nan)
    p = pixel_rays(d.shape, np.asarray(K, dtype=np.float64)) * d[..., None]
    T = np.asarray(T_map_optical, dtype=np.float64)
    return p @ T[:3, :3].T + T[:3, 3]


def backproject(depth: np.ndarray, K: np.ndarray, T_map_optical: np.ndarray, stride: int = 1) -> np.ndarray:
    """(N,3) map points of the valid depth pixels, every `stride`-th row and column."""
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    d = np.asarray(depth, dtype=np.float64)
    rays = pixel_rays(d.shape, np.asarray(K, dtype=np.float64))[::stride, ::stride]
    d = d[::stride, ::stride]
    ok = np.isfinite(d) & (d > 0)
    p = rays[ok] * d[ok, None]
    T = np.asarray(T_map_optical, dtype=np.float64)
    return p @ T[:3, :3].T + T[:3, 3]


def object_center(points: np.ndarray, camera_xy: np.ndarray, percentile: float = 2.0) -> np.ndarray:
    """Center of an object estimated from its visible surface points (N,3), seen from `camera_xy`.

    The camera sees only the near side, so the points' median lies up to half the object's depth
    short of its center. Assuming the depth along the horizontal viewing direction equals the width
    across it (exact for spheres, cylinders and boxes seen on a diagonal), the center is the nearest
    surface plus half the width, mid-width across; its height is the middle of the height range.
    Percentiles (`percentile`, 100 - `percentile`) stand in for min and max.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    cam = np.asarray(camera_xy, dtype=np.float64)[:2]
    rel = p[:, :2] - cam
    along = np.median(rel, axis=0)
    dist = float(np.linalg.norm(along))
    if dist < 1e-9:
        return np.median(p, axis=0)
    ahead = along / dist
    across = np.array([-ahead[1], ahead[0]])
    a, b = rel @ ahead, rel @ across
    q = (percentile, 100.0 - percentile)
    b_lo, b_hi = np.percentile(b, q)
    z_lo, z_hi = np.percentile(p[:, 2], q)
    front = float(np.percentile(a, percentile))
    xy = cam + ahead * (front + (b_hi - b_lo) / 2.0) + across * (b_lo + b_hi) / 2.0
    return np.array([xy[0], xy[1], (z_lo + z_hi) / 2.0])
