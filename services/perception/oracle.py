"""The oracle detector: perfect detections read from the simulator's label image (no learning, no noise).

One detection per distinct label value of a known class (objects and receptacles), score 1.0, its
pixel box from the label mask and its 3D evidence from the depth pixels under the mask
(`masks.mask_detection`). Receptacle pixels carry instance 0, so all visible receptacles of one class
form one detection.
"""

from __future__ import annotations

import numpy as np

from services.perception.masks import EXTENT_PERCENTILES, mask_box, mask_detection
from world.camera import pixel_points, scaled_pixels
from world.detection import Detection
from world.vocabulary import LABEL_STRIDE, decode_label

ORACLE_SCORE = 1.0
MIN_PIXELS = 4


def oracle_detections(
    labels: np.ndarray,
    depth: np.ndarray,
    K: np.ndarray,
    T_map_optical: np.ndarray,
    min_pixels: int = MIN_PIXELS,
    percentiles: tuple[float, float] = EXTENT_PERCENTILES,
) -> list[Detection]:
    """Detections of every labelled class instance with at least `min_pixels` pixels of valid depth
    (pixels of a 160x120 frame: scaled with the labels' resolution)."""
    labels = np.asarray(labels)
    if labels.shape != np.shape(depth):
        raise ValueError(f"labels {labels.shape} and depth {np.shape(depth)} differ in shape")
    points = pixel_points(depth, K, T_map_optical)
    need = scaled_pixels(min_pixels, labels.shape)
    cam_xy = np.asarray(T_map_optical, dtype=np.float64)[:2, 3]
    out: list[Detection] = []
    for value in np.unique(labels[labels >= LABEL_STRIDE]):
        cls_id, instance = decode_label(int(value))
        mask = labels == value
        det = mask_detection(cls_id, ORACLE_SCORE, mask_box(mask), mask, points, cam_xy, need, percentiles,
                             instance)
        if det is not None:
            out.append(det)
    return out
