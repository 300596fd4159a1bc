"""What a recording shows of the robot's mind, as rerun archetypes: maps on the floor, detections, object tracks."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np
import rerun as rr
from matplotlib import colormaps

from world.grid import GridSpec
from world.vocabulary import CLASS_NAMES, OBJECT_CLASSES

SEEN = 0.05  # a class layer is drawn once some cell holds this much probability
CLASS_RGB = {
    name: tuple(int(255 * c) for c in rgb)
    for name, rgb in zip(CLASS_NAMES, colormaps["tab20"](np.linspace(0, 1, len(CLASS_NAMES))), strict=True)
}


def occupancy_gray(data: np.ndarray, spec: GridSpec) -> np.ndarray:
    """An occupancy grid (int8: -1 unknown, 0..100) as gray levels: unknown mid grey, free white, occupied black."""
    grid = np.asarray(data, dtype=np.int16).reshape(spec.shape)
    return np.where(grid < 0, 128, 255 - (np.clip(grid, 0, 100) * 255) // 100).astype(np.uint8)


def class_overlay(prob: np.ndarray, rgb: Sequence[int]) -> np.ndarray:
    """One class's probability layer as an RGBA image: the class's color, as opaque as the cell is likely."""
    h, w = prob.shape
    out = np.empty((h, w, 4), np.uint8)
    out[..., :3] = np.asarray(rgb[:3], np.uint8)
    out[..., 3] = (np.clip(prob, 0.0, 1.0) * 230).astype(np.uint8)
    return out


def grid_map(image: np.ndarray, spec: GridSpec, z: float) -> rr.GridMap:
    """A gray (H, W) or RGBA (H, W, 4) image of the map frame's grid as a rerun GridMap lying at height z."""
    h, w = image.shape[:2]
    model = "L" if image.ndim == 2 else "RGBA"
    fmt = rr.components.ImageFormat(width=w, height=h, color_model=model, channel_datatype="U8")
    return rr.GridMap(data=np.ascontiguousarray(image).tobytes(), format=fmt, cell_size=spec.resolution,
                      translation=[spec.origin_x, spec.origin_y, z])


def seen_classes(probs: np.ndarray) -> list[int]:
    """The object classes (neither background nor receptacles) a (H, W, C) map holds somewhere."""
    return [c for c in range(1, min(probs.shape[2], len(OBJECT_CLASSES) + 1))
            if float(probs[..., c].max(initial=0.0)) >= SEEN]


def entity_name(class_name: str) -> str:
    """A class name as one entity path part (no spaces)."""
    return class_name.replace(" ", "_")


def detection_boxes(detections: Sequence[Any]) -> rr.Boxes2D:
    """A frame's detections as image boxes labelled with class and score."""
    boxes = np.array([list(d.box) for d in detections], dtype=np.float32).reshape(-1, 4)
    return rr.Boxes2D(mins=boxes[:, :2], sizes=boxes[:, 2:] - boxes[:, :2],
                      labels=[f"{d.class_name} {d.score:.2f}" for d in detections],
                      colors=[CLASS_RGB.get(d.class_name, (255, 255, 255)) for d in detections],
                      class_ids=[int(d.class_id) for d in detections])


def track_boxes(tracks: Sequence[Any]) -> rr.Boxes3D:
    """The semantic map's object tracks (those that count) as 3D boxes labelled with class and observations."""
    names = [CLASS_NAMES[t.class_id] if 0 <= t.class_id < len(CLASS_NAMES) else "?" for t in tracks]
    return rr.Boxes3D(centers=[(t.position.x, t.position.y, t.position.z) for t in tracks],
                      half_sizes=[(max(t.extent.x, 0.02) / 2, max(t.extent.y, 0.02) / 2, max(t.extent.z, 0.02) / 2)
                                  for t in tracks],
                      labels=[f"{n} ({t.observations} views)" for n, t in zip(names, tracks, strict=True)],
                      colors=[CLASS_RGB.get(n, (255, 255, 255)) for n in names])


def depth_png(depth: np.ndarray) -> rr.EncodedDepthImage:
    """A depth image (float metres, NaN where nothing) as a lossless 16-bit PNG in millimetres."""
    mm = np.nan_to_num(np.clip(depth * 1000.0, 0, 65535), nan=0.0).astype(np.uint16)
    ok, blob = cv2.imencode(".png", mm)
    if not ok:
        raise ValueError("depth image could not be encoded")
    return rr.EncodedDepthImage(blob.tobytes(), media_type="image/png", meter=1000.0)
