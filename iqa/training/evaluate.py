"""Detector evaluation on held-out frames: mAP@0.5, per-class AP, precision and recall, pixel-class IoU.

Object instances with fewer than `min_pixels` visible pixels are "difficult": a prediction that
matches one is neither a hit nor a false alarm, and they are not counted as misses (as VOC does).
Pixel counts (the difficulty floor and the size bins) are counted as on a 160x120 frame, so that
frames of a finer camera are scored on the same instances.
AP is the area under the all-points interpolated precision-recall curve (VOC 2010+).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from iqa.training.store import FrameArrays
from iqa.training.targets import ground_truth
from services.perception.learned.decode import BoxPrediction, box_iou
from services.perception.learned.detector import Prediction
from world.camera import pixel_scale
from world.vocabulary import CLASS_NAMES, OBJECT_CLASSES

EVAL_MIN_PIXELS = 12
SIZE_BINS = (12, 25, 50, 100)  # visible pixels: bins [12, 25), [25, 50), [50, 100), [100, ...)
AP_THRESHOLD = 0.01  # score floor of the predictions ranked for AP


@dataclass
class EvalReport:
    """Scores of a detector on a frame set."""

    map50: float
    ap: dict[str, float]
    precision: dict[str, float]
    recall: dict[str, float]
    instances: dict[str, int]
    recall_by_size: dict[str, dict[str, float]]  # class -> size bin -> recall at the score threshold
    pixel_iou: dict[str, float]
    frames: int
    min_pixels: int
    score_threshold: float
    seconds: float
    ms_per_frame: float
    extra: dict[str, object] = field(default_factory=dict)

    def to_dict(self) -> dict[str, object]:
        """Plain dict (JSON)."""
        return asdict(self)


def average_precision(scores: np.ndarray, hits: np.ndarray, n_gt: int) -> float:
    """All-points interpolated AP of ranked predictions (hit flags) against n_gt instances."""
    if n_gt == 0:
        return float("nan")
    order = np.argsort(-scores, kind="stable")
    tp = np.cumsum(hits[order])
    fp = np.cumsum(~hits[order])
    recall = tp / n_gt
    precision = tp / np.maximum(tp + fp, 1)
    r = np.concatenate([[0.0], recall, [1.0]])
    p = np.concatenate([[1.0], precision, [0.0]])
    p = np.maximum.accumulate(p[::-1])[::-1]
    return float(np.sum((r[1:] - r[:-1]) * p[1:]))


def size_bin(pixels: int) -> str:
    """The label of an instance's size bin (visible pixels)."""
    for lo, hi in zip(SIZE_BINS[:-1], SIZE_BINS[1:], strict=True):
        if pixels < hi:
            return f"{lo}-{hi - 1}"
    return f"{SIZE_BINS[-1]}+"


def match_frame(preds: list[BoxPrediction], classes: np.ndarray, boxes: np.ndarray, difficult: np.ndarray,
                iou: float) -> tuple[list[tuple[int, float, bool]], np.ndarray]:
    """(class, score, hit) of each counted prediction of one frame, greedy by score, difficult matches dropped;
    and per true instance the score of the prediction that matched it (0 if none)."""
    taken = np.zeros(len(classes), dtype=bool)
    taken_score = np.zeros(len(classes))
    out = []
    for p in sorted(preds, key=lambda q: -q.score):
        same = np.nonzero(classes == p.cls)[0]
        if len(same):
            overlaps = box_iou(np.asarray(p.box), boxes[same])
            overlaps[taken[same] & ~difficult[same]] = -1.0
            best = int(np.argmax(overlaps))
            if overlaps[best] >= iou:
                g = same[best]
                if difficult[g]:
                    continue
                taken[g] = True
                taken_score[g] = p.score
                out.append((p.cls, p.score, True))
                continue
        out.append((p.cls, p.score, False))
    return out, taken_score


def evaluate(predict: Callable[[np.ndarray, np.ndarray, float], Prediction], frames: FrameArrays,
             score_threshold: float, min_pixels: int = EVAL_MIN_PIXELS, iou: float = 0.5,
             progress: Callable[[int, int], None] | None = None) -> EvalReport:
    """Score `predict(color, depth, score_floor)` on every frame."""
    k = len(OBJECT_CLASSES)
    ranked: list[tuple[int, float, bool]] = []
    n_gt = np.zeros(k, dtype=int)
    inter = np.zeros(len(CLASS_NAMES))
    union = np.zeros(len(CLASS_NAMES))
    by_size: dict[tuple[int, str], list[int]] = {}  # (class, bin) -> [found, instances]
    start = time.perf_counter()
    infer = 0.0
    for i in range(len(frames)):
        t0 = time.perf_counter()
        pred = predict(frames.color[i], frames.depth[i], AP_THRESHOLD)
        infer += time.perf_counter() - t0
        gt = ground_truth(frames.labels[i])
        pixels = gt.pixels / pixel_scale(frames.labels[i].shape)
        difficult = pixels < min_pixels
        np.add.at(n_gt, gt.classes[~difficult], 1)
        rows, taken_score = match_frame(pred.boxes, gt.classes, gt.boxes, difficult, iou)
        ranked += rows
        for g in np.nonzero(~difficult)[0]:
            tally = by_size.setdefault((int(gt.classes[g]), size_bin(int(pixels[g]))), [0, 0])
            tally[0] += bool(taken_score[g] >= score_threshold)
            tally[1] += 1
        truth = frames.labels[i] // 256
        for c in range(1, len(CLASS_NAMES)):
            a, b = pred.pixel_class == c, truth == c
            inter[c] += np.sum(a & b)
            union[c] += np.sum(a | b)
        if progress is not None:
            progress(i + 1, len(frames))
    ap, precision, recall = {}, {}, {}
    for c in range(k):
        rows = [(s, h) for cls, s, h in ranked if cls == c]
        scores = np.array([s for s, _ in rows])
        hits = np.array([h for _, h in rows], dtype=bool)
        name = OBJECT_CLASSES[c]
        ap[name] = average_precision(scores, hits, int(n_gt[c]))
        kept = scores >= score_threshold
        tp = int(np.sum(hits & kept))
        precision[name] = tp / max(int(kept.sum()), 1)
        recall[name] = tp / n_gt[c] if n_gt[c] else float("nan")
    valid = [v for v in ap.values() if np.isfinite(v)]
    seconds = time.perf_counter() - start
    return EvalReport(
        map50=float(np.mean(valid)) if valid else float("nan"), ap=ap, precision=precision, recall=recall,
        instances={OBJECT_CLASSES[c]: int(n_gt[c]) for c in range(k)},
        recall_by_size={OBJECT_CLASSES[c]: {b: by_size[c, b][0] / by_size[c, b][1] for b in map(size_bin, SIZE_BINS)
                                            if (c, b) in by_size} for c in range(k)},
        pixel_iou={CLASS_NAMES[c]: float(inter[c] / union[c]) for c in range(1, len(CLASS_NAMES)) if union[c] > 0},
        frames=len(frames), min_pixels=min_pixels, score_threshold=score_threshold, seconds=seconds,
        ms_per_frame=1000.0 * infer / max(len(frames), 1))
