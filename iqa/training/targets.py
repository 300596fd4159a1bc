"""Ground truth from instance labels: object boxes, the network's input tensor and its training targets.

Assignment (anchor-free, as YOLOX/FCOS center sampling): a grid cell is positive for a box when its
center lies inside the box and within `CENTER_RADIUS` cells of the box center; the cell holding the
box center is always positive; a cell claimed by several boxes takes the smallest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.perception.learned.model import INPUT_MULTIPLE, STRIDE, padded_size
from services.perception.masks import mask_box
from world.vocabulary import LABEL_STRIDE, OBJECT_CLASSES

CENTER_RADIUS = 2.5  # cells
MIN_TRAIN_PIXELS = 3  # visible pixels of an instance for it to be a training box
IGNORE = 255  # pixel class of padding
NUM_OBJECT_CLASSES = len(OBJECT_CLASSES)


@dataclass(frozen=True)
class GroundTruth:
    """Object instances of one frame: class index 0..12 (class id - 1), box (u0,v0,u1,v1), pixel count."""

    classes: np.ndarray  # (N,) int64
    boxes: np.ndarray  # (N,4) float32, upper bounds exclusive
    pixels: np.ndarray  # (N,) int64


def ground_truth(labels: np.ndarray, min_pixels: int = 1) -> GroundTruth:
    """Boxes of every object instance of a label image with at least `min_pixels` pixels."""
    values, counts = np.unique(labels[(labels >= LABEL_STRIDE) & (labels < (NUM_OBJECT_CLASSES + 1) * LABEL_STRIDE)],
                               return_counts=True)
    keep = [(int(v), int(c)) for v, c in zip(values, counts, strict=True) if c >= min_pixels and v % LABEL_STRIDE]
    boxes = [mask_box(labels == v) for v, _ in keep]
    return GroundTruth(np.array([v // LABEL_STRIDE - 1 for v, _ in keep], dtype=np.int64),
                       np.array(boxes, dtype=np.float32).reshape(-1, 4), np.array([c for _, c in keep], dtype=np.int64))


def pixel_classes(labels: np.ndarray, multiple: int = INPUT_MULTIPLE) -> np.ndarray:
    """(Hp,Wp) uint8 class id per pixel (0: none), IGNORE on padding to the input multiple."""
    h, w = labels.shape
    hp, wp = padded_size(h, w, multiple)
    out = np.full((hp, wp), IGNORE, dtype=np.uint8)
    out[:h, :w] = labels // LABEL_STRIDE
    return out


def cell_targets(gt: GroundTruth, shape: tuple[int, int], stride: int = STRIDE) -> tuple[np.ndarray, np.ndarray]:
    """Per cell of the `stride` grid of an (Hp,Wp) input: the assigned class index (-1: none) and its box (gh,gw,4)."""
    gh, gw = shape[0] // stride, shape[1] // stride
    cls = np.full((gh, gw), -1, dtype=np.int64)
    box = np.zeros((gh, gw, 4), dtype=np.float32)
    area = np.full((gh, gw), np.inf)
    cy, cx = (np.arange(gh) + 0.5) * stride, (np.arange(gw) + 0.5) * stride
    for k, b in zip(gt.classes, gt.boxes, strict=True):
        u0, v0, u1, v1 = (float(x) for x in b)
        mu, mv = (u0 + u1) / 2, (v0 + v1) / 2
        r = CENTER_RADIUS * stride
        inside = (((cy[:, None] > v0) & (cy[:, None] < v1) & (np.abs(cy[:, None] - mv) <= r))
                  & ((cx[None, :] > u0) & (cx[None, :] < u1) & (np.abs(cx[None, :] - mu) <= r)))
        inside[min(int(mv // stride), gh - 1), min(int(mu // stride), gw - 1)] = True
        a = (u1 - u0) * (v1 - v0)
        take = inside & (a < area)
        cls[take], area[take] = k, a
        box[take] = (u0, v0, u1, v1)
    return cls, box
