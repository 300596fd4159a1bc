"""Detector evaluation on held-out frames: mAP@0.5, per-class AP, precision and recall, pixel-class IoU, and
AP and recall by size.

Object instances with fewer than `min_pixels` visible pixels are "difficult": a prediction that
matches one is neither a hit nor a false alarm, and they are not counted as misses (as VOC does).
Pixel counts (the difficulty floor and the size bins) are counted as on a 160x120 frame, so that
frames of a finer camera are scored on the same instances.
AP is the area under the all-points interpolated precision-recall curve (VOC 2010+).

AP by size follows COCO's rule: in a size bin, true instances of other sizes are ignored like difficult ones
(a prediction matching one is dropped), and so is an unmatched prediction whose own size is outside the bin.
A prediction's size is its box area times its class's median ratio of visible pixels to box area over the
frame set's true instances (a box is larger than the pixels an object shows in it).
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
SIZE_BINS = (12, 24, 48)  # visible pixels: bins [12, 24), [24, 48), [48, ...)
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
    ap_by_size: dict[str, dict[str, float]]  # class -> size bin -> AP@0.5 (COCO's rule for the other sizes)
    map50_by_size: dict[str, float]  # size bin -> mean over the classes with instances of that size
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


def size_bins() -> list[str]:
    """The labels of the size bins, smallest first."""
    return [size_bin(b) for b in SIZE_BINS]


def match_frame(preds: list[BoxPrediction], classes: np.ndarray, boxes: np.ndarray, difficult: np.ndarray,
                iou: float, counts_unmatched: Callable[[BoxPrediction], bool] | None = None,
                ) -> tuple[list[tuple[int, float, bool]], np.ndarray]:
    """(class, score, hit) of each counted prediction of one frame, greedy by score, difficult matches dropped
    (and unmatched predictions for which `counts_unmatched` says no); and per true instance the score of the
    prediction that matched it (0 if none)."""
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
        if counts_unmatched is None or counts_unmatched(p):
            out.append((p.cls, p.score, False))
    return out, taken_score


def _box_areas(boxes: np.ndarray) -> np.ndarray:
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    return np.maximum(b[:, 2] - b[:, 0], 1.0) * np.maximum(b[:, 3] - b[:, 1], 1.0)


def fill_ratios(frames: FrameArrays) -> np.ndarray:
    """Per object class, the median ratio of an instance's visible pixels to its box's area (1 if unseen)."""
    ratios: list[list[float]] = [[] for _ in OBJECT_CLASSES]
    for labels in frames.labels:
        gt = ground_truth(labels)
        for c, r in zip(gt.classes, gt.pixels / _box_areas(gt.boxes), strict=True):
            ratios[int(c)].append(float(r))
    return np.array([np.median(r) if r else 1.0 for r in ratios])


def class_rows(ranked: list[tuple[int, float, bool]], c: int) -> tuple[np.ndarray, np.ndarray]:
    """Scores and hit flags of the ranked (class, score, hit) rows of class c."""
    rows = [(s, h) for cls, s, h in ranked if cls == c]
    return np.array([s for s, _ in rows]), np.array([h for _, h in rows], dtype=bool)


def ap_table(ranked: list[tuple[int, float, bool]], n_gt: np.ndarray) -> dict[str, float]:
    """AP@0.5 per object class of ranked (class, score, hit) rows against n_gt instances per class."""
    return {name: average_precision(*class_rows(ranked, c), int(n_gt[c])) for c, name in enumerate(OBJECT_CLASSES)}


def evaluate(predict: Callable[[np.ndarray, np.ndarray, float], Prediction], frames: FrameArrays,
             score_threshold: float, min_pixels: int = EVAL_MIN_PIXELS, iou: float = 0.5,
             progress: Callable[[int, int], None] | None = None) -> EvalReport:
    """Score `predict(color, depth, score_floor)` on every frame."""
    k, bins = len(OBJECT_CLASSES), size_bins()
    ranked: list[tuple[int, float, bool]] = []
    ranked_by_size: dict[str, list[tuple[int, float, bool]]] = {b: [] for b in bins}
    n_gt = np.zeros(k, dtype=int)
    n_gt_by_size = {b: np.zeros(k, dtype=int) for b in bins}
    inter = np.zeros(len(CLASS_NAMES))
    union = np.zeros(len(CLASS_NAMES))
    by_size: dict[tuple[int, str], list[int]] = {}  # (class, bin) -> [found, instances]
    fill = fill_ratios(frames)
    start = time.perf_counter()
    infer = 0.0
    for i in range(len(frames)):
        t0 = time.perf_counter()
        pred = predict(frames.color[i], frames.depth[i], AP_THRESHOLD)
        infer += time.perf_counter() - t0
        gt = ground_truth(frames.labels[i])
        scale = pixel_scale(frames.labels[i].shape)
        pixels = gt.pixels / scale
        difficult = pixels < min_pixels
        np.add.at(n_gt, gt.classes[~difficult], 1)
        rows, taken_score = match_frame(pred.boxes, gt.classes, gt.boxes, difficult, iou)
        ranked += rows
        gt_bins = np.array([size_bin(int(p)) for p in pixels])
        pred_bins = {id(p): size_bin(int(_box_areas(np.asarray(p.box))[0] * fill[p.cls] / scale)) for p in pred.boxes}
        for b in bins:
            outside = difficult | (gt_bins != b)
            np.add.at(n_gt_by_size[b], gt.classes[~outside], 1)
            ranked_by_size[b] += match_frame(pred.boxes, gt.classes, gt.boxes, outside, iou,
                                             lambda p, b=b, bins_of=pred_bins: bins_of[id(p)] == b)[0]
        for g in np.nonzero(~difficult)[0]:
            tally = by_size.setdefault((int(gt.classes[g]), gt_bins[g]), [0, 0])
            tally[0] += bool(taken_score[g] >= score_threshold)
            tally[1] += 1
        truth = frames.labels[i] // 256
        for c in range(1, len(CLASS_NAMES)):
            a, b2 = pred.pixel_class == c, truth == c
            inter[c] += np.sum(a & b2)
            union[c] += np.sum(a | b2)
        if progress is not None:
            progress(i + 1, len(frames))
    ap, precision, recall = ap_table(ranked, n_gt), {}, {}
    for c, name in enumerate(OBJECT_CLASSES):
        scores, hits = class_rows(ranked, c)
        kept = scores >= score_threshold
        tp = int(np.sum(hits & kept))
        precision[name] = tp / max(int(kept.sum()), 1)
        recall[name] = tp / n_gt[c] if n_gt[c] else float("nan")
    ap_sized = {b: ap_table(ranked_by_size[b], n_gt_by_size[b]) for b in bins}
    valid = [v for v in ap.values() if np.isfinite(v)]
    seconds = time.perf_counter() - start
    return EvalReport(
        map50=float(np.mean(valid)) if valid else float("nan"), ap=ap, precision=precision, recall=recall,
        instances={OBJECT_CLASSES[c]: int(n_gt[c]) for c in range(k)},
        recall_by_size={OBJECT_CLASSES[c]: {b: by_size[c, b][0] / by_size[c, b][1] for b in bins
                                            if (c, b) in by_size} for c in range(k)},
        ap_by_size={name: {b: ap_sized[b][name] for b in bins if np.isfinite(ap_sized[b][name])}
                    for name in OBJECT_CLASSES},
        map50_by_size={b: float(np.nanmean(list(ap_sized[b].values()))) if any(
            np.isfinite(v) for v in ap_sized[b].values()) else float("nan") for b in bins},
        pixel_iou={CLASS_NAMES[c]: float(inter[c] / union[c]) for c in range(1, len(CLASS_NAMES)) if union[c] > 0},
        frames=len(frames), min_pixels=min_pixels, score_threshold=score_threshold, seconds=seconds,
        ms_per_frame=1000.0 * infer / max(len(frames), 1))
