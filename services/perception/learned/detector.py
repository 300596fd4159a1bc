"""The learned detector behind the `Detector` interface: boxes and pixel classes in, map-frame detections out.

Each predicted object box takes the largest connected part of the pixels inside it that the pixel-class
head gives its class and whose depth lies within half the class's largest dimension of their median
(or, if too few, of the nearest depth layer of the box, as thick as that dimension). A box whose depth spans
more than an object of its class can is dropped (`too_large`: a box on a counter's front face or across two
objects), and of two boxes of a class that show one object (3D centers nearer than two such objects can stand,
or most of one's pixels the other's), the better scored is kept (`one_per_object`). Receptacles come from the
pixel classes alone, one detection per connected part of a receptacle class (the map joins the parts of one
receptacle, as it joins the oracle's views).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch

from services.perception.learned.decode import BoxPrediction, decode
from services.perception.learned.inference import inference_copy
from services.perception.learned.model import DetectorNet
from services.perception.learned.preprocess import input_array
from services.perception.learned.weights import DEFAULT_WEIGHTS, load_weights
from services.perception.masks import mask_detection
from world.camera import pixel_points, scaled_pixels
from world.detection import CameraImages, Detection
from world.objects import OBJECT_SHAPES
from world.vocabulary import CLASS_IDS, OBJECT_CLASSES, RECEPTACLE_IDS

OBJECT_DEPTH = {CLASS_IDS[n]: max(OBJECT_SHAPES[n].height, 2 * max(OBJECT_SHAPES[n].half_xy)) for n in OBJECT_CLASSES}
# the largest map-axis extent an upright object of a class shows across (a round one its diameter, a box its
# footprint's diagonal, turned by 45°) and up (its height)
OBJECT_REACH = {CLASS_IDS[n]: (2.0 * s.size[0] if s.kind != "box" else float(np.hypot(s.size[0], s.size[1])), s.height)
                for n, s in OBJECT_SHAPES.items()}
EXTENT_SLACK = 0.02  # metres of depth noise and bleed allowed on top of the oversize factor
# how close two instances of a class can stand, center to center, halved: solids do not pass through one another
# (a round one's radius, half a box's width); nearer detections of one frame are one object seen twice
SAME_OBJECT = {CLASS_IDS[n]: s.size[0] if s.kind != "box" else min(s.size[0], s.size[1]) / 2.0
               for n, s in OBJECT_SHAPES.items()}
SHARED_PIXELS = 0.5  # two boxes of a class resting this much on the same pixels (of the smaller) are one object
NEAR_PERCENTILE = 10.0
RECEPTACLE_MIN_PIXELS = 40  # a receptacle part smaller than this (160x120 pixels) is taken as misread


@dataclass(frozen=True)
class Prediction:
    """The network's reading of one image: object boxes, and per pixel a class id and its probability."""

    boxes: list[BoxPrediction]
    pixel_class: np.ndarray  # (H,W) uint8 class id (0: none)
    pixel_score: np.ndarray  # (H,W) float32


Window = tuple[slice, slice]


def largest_component(mask: np.ndarray) -> np.ndarray:
    """The largest 8-connected part of a mask (a box's stray pixels of a neighbouring object dropped)."""
    parts = components(mask, 1)
    if not parts:
        return mask
    window, part = max(parts, key=lambda p: np.count_nonzero(p[1]))
    out = np.zeros(mask.shape, dtype=bool)
    out[window] = part
    return out


def components(mask: np.ndarray, min_pixels: int) -> list[tuple[Window, np.ndarray]]:
    """The 8-connected parts of a mask with at least `min_pixels` pixels, each as its bounding window and its
    mask there (stray misread pixels dropped; labelled on the mask's bounds only)."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if len(rows) == 0 or mask.sum() < min_pixels:
        return []
    r0, c0 = int(rows[0]), int(cols[0])
    n, labels, stats, _ = cv2.connectedComponentsWithStats(
        mask[r0:rows[-1] + 1, c0:cols[-1] + 1].astype(np.uint8), connectivity=8)
    out = []
    for i in range(1, n):
        x, y, w, h, area = (int(v) for v in stats[i])
        if area >= min_pixels:
            window = (slice(r0 + y, r0 + y + h), slice(c0 + x, c0 + x + w))
            out.append((window, labels[y:y + h, x:x + w] == i))
    return out


def too_large(det: Detection, oversize: float) -> bool:
    """Whether an object detection's 3D extent exceeds what its class can show (OBJECT_REACH) by more than
    `oversize` times plus EXTENT_SLACK; 0 checks nothing."""
    if oversize <= 0.0:
        return False
    across, height = OBJECT_REACH[det.cls_id]
    return (max(det.extent[0], det.extent[1]) > oversize * across + EXTENT_SLACK
            or det.extent[2] > oversize * height + EXTENT_SLACK)


@dataclass(frozen=True)
class Found:
    """An object detection with the image pixels it rests on (flat indices, ascending)."""

    det: Detection
    pixels: np.ndarray


def same_object(a: Found, b: Found) -> bool:
    """Whether two detections of a class show one object: their 3D centers stand nearer than two such objects
    can, or most of the smaller one's pixels are the other's (a box on part of an object, as on a spoon's bowl,
    whose center lies a few cm from the whole's)."""
    if a.det.cls_id != b.det.cls_id:
        return False
    if np.linalg.norm(np.subtract(a.det.position, b.det.position)) < SAME_OBJECT[a.det.cls_id]:
        return True
    shared = np.intersect1d(a.pixels, b.pixels, assume_unique=True).size
    return shared >= SHARED_PIXELS * min(a.pixels.size, b.pixels.size)


def one_per_object(found: list[Found]) -> list[Detection]:
    """The detections less those that show the same object as a better-scored one (`same_object`)."""
    kept: list[Found] = []
    for f in sorted(found, key=lambda f: -f.det.score):
        if not any(same_object(k, f) for k in kept):
            kept.append(f)
    return [k.det for k in kept]


def pixel_classes(probs: torch.Tensor, stride: int, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel of a (h, w) frame the class and probability of (C,gh,gw) grid probabilities upsampled bilinearly.

    Only classes that reach 1/C somewhere on the grid are upsampled: an upsampled pixel's classes still sum
    to one, so its most likely class has at least 1/C, which a class below that on every cell cannot reach.
    """
    h, w = size
    n = probs.shape[0]
    keep = torch.nonzero(probs.amax(dim=(1, 2)) >= 1.0 / n - 1e-6).flatten()  # (a little slack for rounding)
    grid = probs[keep].permute(1, 2, 0).contiguous().numpy()
    up = cv2.resize(grid, (grid.shape[1] * stride, grid.shape[0] * stride), interpolation=cv2.INTER_LINEAR)
    up = up.reshape(up.shape[0], up.shape[1], -1)[:h, :w]  # one kept class: cv2 drops the channel axis
    score, best = torch.from_numpy(up).max(dim=2)
    return keep.numpy().astype(np.uint8)[best.numpy()], score.numpy()


class LearnedDetector:
    """A trained `DetectorNet` as a `Detector`."""

    name = "learned"
    images = frozenset({"color", "depth"})

    def __init__(self, net: DetectorNet, provenance: dict[str, Any] | None = None, score_threshold: float = 0.35,
                 nms_iou: float = 0.5, min_pixels: int = 4, threads: int = 1, max_oversize: float = 1.25,
                 bf16: bool = False) -> None:
        self.net, self.provenance = net, dict(provenance or {})
        self.max_oversize, self.bf16 = max_oversize, bf16
        self.inference_net = inference_copy(net, bf16)
        self.score_threshold, self.nms_iou, self.min_pixels = score_threshold, nms_iou, min_pixels
        self.threads = threads

    @classmethod
    def load(cls, weights: str | Path = DEFAULT_WEIGHTS, **kwargs: Any) -> LearnedDetector:
        """The detector of a weights file (WeightsError if it is missing or does not fit)."""
        net, provenance = load_weights(weights)
        return cls(net, provenance, **kwargs)

    def network_input(self, color: np.ndarray, depth: np.ndarray) -> torch.Tensor:
        """The inference network's input batch of one frame, in its precision."""
        x = torch.from_numpy(input_array(color, depth, self.net.config.input_multiple))[None]
        return x.to(torch.bfloat16) if self.bf16 else x

    @torch.inference_mode()
    def predict(self, color: np.ndarray, depth: np.ndarray, score_threshold: float | None = None) -> Prediction:
        """Boxes and pixel classes of one frame."""
        if color.shape[:2] != depth.shape:
            raise ValueError(f"color {color.shape} and depth {depth.shape} differ in size")
        trained = self.provenance.get("frame_size")
        if trained is not None and list(depth.shape) != list(trained):
            raise ValueError(f"the detector was trained on {trained[1]}x{trained[0]} frames, not "
                             f"{depth.shape[1]}x{depth.shape[0]}: set the camera to its resolution")
        if torch.get_num_threads() != self.threads:
            torch.set_num_threads(self.threads)
        h, w = depth.shape
        config = self.net.config
        outputs = self.inference_net(self.network_input(color, depth))
        cls_logits, distances, seg_logits = (t.float().contiguous() for t in outputs)
        thr = self.score_threshold if score_threshold is None else score_threshold
        boxes = decode(cls_logits[0], distances[0], (h, w), config.head_stride, thr, self.nms_iou)
        rows, cols = -(-h // config.seg_stride), -(-w // config.seg_stride)
        probs = seg_logits[0, :, :rows, :cols].softmax(0)  # softmax on the grid, then upsampled: cheaper
        return Prediction(boxes, *pixel_classes(probs, config.seg_stride, (h, w)))

    def detect(self, frame: CameraImages, K: np.ndarray, T_map_optical: np.ndarray) -> list[Detection]:
        """Detections of one frame in the map frame."""
        if frame.color is None:
            raise ValueError("the learned detector needs the camera's color image")
        pred = self.predict(frame.color, frame.depth)
        points = pixel_points(frame.depth, K, T_map_optical)
        cam_xy = np.asarray(T_map_optical, dtype=np.float64)[:2, 3]
        out = one_per_object([f for b in pred.boxes if (f := self._object(b, pred, frame.depth, points, cam_xy))
                              is not None and not too_large(f.det, self.max_oversize)])
        need = scaled_pixels(self.min_pixels, frame.depth.shape)
        part = scaled_pixels(RECEPTACLE_MIN_PIXELS, frame.depth.shape)
        for cls_id in sorted(RECEPTACLE_IDS):
            for (rows, cols), mask in components(pred.pixel_class == cls_id, part):
                box = (cols.start, rows.start, cols.stop, rows.stop)
                score = float(pred.pixel_score[rows, cols][mask].mean())
                det = mask_detection(cls_id, score, box, mask, points[rows, cols], cam_xy, need)
                if det is not None:
                    out.append(det)
        return out

    def _object(self, b: BoxPrediction, pred: Prediction, depth: np.ndarray, points: np.ndarray,
                cam_xy: np.ndarray) -> Found | None:
        """An object detection from a box: its pixels of the box's class, else its nearest depth layer."""
        cls_id = b.cls + 1
        u0, v0 = int(np.floor(b.box[0])), int(np.floor(b.box[1]))
        u1, v1 = max(int(np.ceil(b.box[2])), u0 + 1), max(int(np.ceil(b.box[3])), v0 + 1)
        window = (slice(v0, v1), slice(u0, u1))  # all the evidence lies inside the box
        d = depth[window]
        finite = np.isfinite(d)
        need = scaled_pixels(self.min_pixels, depth.shape)
        mask = (pred.pixel_class[window] == cls_id) & finite
        if mask.sum() >= need:  # drop pixels bled onto what lies nearer or farther than the object
            mask &= np.abs(d - np.median(d[mask])) <= OBJECT_DEPTH[cls_id] / 2
        if mask.sum() < need:
            if not finite.any():
                return None
            near = np.percentile(d[finite], NEAR_PERCENTILE)
            mask = finite & (d <= near + OBJECT_DEPTH[cls_id])
        part = largest_component(mask)
        det = mask_detection(cls_id, b.score, (u0, v0, u1, v1), part, points[window], cam_xy, need)
        if det is None:
            return None
        rows, cols = np.nonzero(part)
        return Found(det, (rows + v0) * depth.shape[1] + cols + u0)
