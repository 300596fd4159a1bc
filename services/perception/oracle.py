"""The oracle detector: perfect detections read from the simulator's label image (no learning, no noise).

One detection per distinct label value of a known class (objects and receptacles), score 1.0, its
pixel box from the label mask and its 3D evidence from the depth pixels under the mask: the extent is
the size of the points' 5-95 percentile box; the position is the object's center estimated from its
visible surface (`object_center`) for objects, the percentile box's center for receptacles (of which
a view shows only a part). Receptacle pixels carry instance 0, so all visible receptacles of one
class form one detection.
"""

from __future__ import annotations

import numpy as np

from iqa.vocabulary import CLASS_IDS, LABEL_STRIDE, RECEPTACLE_CLASSES, decode_label
from services.perception.detection import Detection
from services.perception.geometry import object_center, pixel_points

ORACLE_SCORE = 1.0
MIN_PIXELS = 4
EXTENT_PERCENTILES = (5.0, 95.0)
RECEPTACLE_IDS = frozenset(CLASS_IDS[n] for n in RECEPTACLE_CLASSES)


def label_box(rows: np.ndarray, cols: np.ndarray) -> tuple[int, int, int, int]:
    """Pixel box (u0, v0, u1, v1) of mask pixels, upper bounds exclusive."""
    return int(cols.min()), int(rows.min()), int(cols.max()) + 1, int(rows.max()) + 1


def percentile_box(points: np.ndarray, percentiles: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Centre and size of the map-axis-aligned percentile box of (N,3) points."""
    lo, hi = np.percentile(points, percentiles, axis=0)
    return (lo + hi) / 2.0, hi - lo


def _vec(a: np.ndarray) -> tuple[float, float, float]:
    return float(a[0]), float(a[1]), float(a[2])


def oracle_detections(
    labels: np.ndarray,
    depth: np.ndarray,
    K: np.ndarray,
    T_map_optical: np.ndarray,
    min_pixels: int = MIN_PIXELS,
    percentiles: tuple[float, float] = EXTENT_PERCENTILES,
) -> list[Detection]:
    """Detections of every labelled class instance with at least `min_pixels` pixels of valid depth."""
    labels = np.asarray(labels)
    if labels.shape != np.shape(depth):
        raise ValueError(f"labels {labels.shape} and depth {np.shape(depth)} differ in shape")
    points = pixel_points(depth, K, T_map_optical)
    valid = np.isfinite(points[..., 2])
    cam_xy = np.asarray(T_map_optical, dtype=np.float64)[:2, 3]
    out: list[Detection] = []
    for value in np.unique(labels[labels >= LABEL_STRIDE]):
        cls_id, instance = decode_label(int(value))
        mask = labels == value
        rows, cols = np.nonzero(mask & valid)
        if rows.size < max(min_pixels, 1):
            continue
        pts = points[rows, cols]
        center, size = percentile_box(pts, percentiles)
        position = center if cls_id in RECEPTACLE_IDS else object_center(pts, cam_xy)
        out.append(Detection(
            cls_id=cls_id, score=ORACLE_SCORE, box=label_box(*np.nonzero(mask)), position=_vec(position),
            extent=_vec(size), n_points=int(rows.size), instance_hint=instance,
        ))
    return out
