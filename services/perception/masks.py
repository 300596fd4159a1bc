"""From a pixel mask to a detection: the 3D evidence of the depth pixels under it (shared by all detectors)."""

from __future__ import annotations

import numpy as np

from world.camera import object_center
from world.detection import Detection
from world.vocabulary import RECEPTACLE_IDS

EXTENT_PERCENTILES = (5.0, 95.0)


def mask_box(mask: np.ndarray) -> tuple[int, int, int, int]:
    """Pixel box (u0, v0, u1, v1) of a non-empty mask, upper bounds exclusive."""
    rows, cols = np.nonzero(mask)
    return int(cols.min()), int(rows.min()), int(cols.max()) + 1, int(rows.max()) + 1


def percentile_box(points: np.ndarray, percentiles: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Centre and size of the map-axis-aligned percentile box of (N,3) points."""
    lo, hi = np.percentile(points, percentiles, axis=0)
    return (lo + hi) / 2.0, hi - lo


def _vec(a: np.ndarray) -> tuple[float, float, float]:
    return float(a[0]), float(a[1]), float(a[2])


def mask_detection(cls_id: int, score: float, box: tuple[int, int, int, int], mask: np.ndarray,
                   points: np.ndarray, camera_xy: np.ndarray, min_pixels: int,
                   percentiles: tuple[float, float] = EXTENT_PERCENTILES,
                   instance_hint: int | None = None) -> Detection | None:
    """A detection from the map points (H,W,3; NaN: no depth) under `mask`; None with too few of them.

    The extent is the size of the points' percentile box; the position is the object's center
    estimated from its visible surface for objects, the percentile box's center for receptacles (of
    which a view shows only a part).
    """
    valid = mask & np.isfinite(points[..., 2])
    n = int(valid.sum())
    if n < max(min_pixels, 1):
        return None
    pts = points[valid]
    center, size = percentile_box(pts, percentiles)
    position = center if cls_id in RECEPTACLE_IDS else object_center(pts, camera_xy)
    return Detection(cls_id=cls_id, score=float(score), box=box, position=_vec(position), extent=_vec(size),
                     n_points=n, instance_hint=instance_hint)
