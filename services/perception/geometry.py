"""Camera geometry shared by the detectors and the maps: depth images back-projected to the map frame."""

from __future__ import annotations

import numpy as np


def pixel_rays(shape: tuple[int, int], K: np.ndarray) -> np.ndarray:
    """(H,W,3) optical-frame rays with z = 1 through every pixel centre (x right, y down, z forward)."""
    h, w = shape
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    return np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)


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
