"""Where the learned detector's AP is lost, per class, on held-out frames.

Each prediction at or above the score threshold that is no hit is put in one bin: a duplicate (IoU >= 0.5
with an instance of its class already matched), badly placed (IoU 0.1-0.5 with one of its class), another
class's object (IoU >= 0.3 with an instance of another class: a confusion) or background. Each counted
instance not found is missed for a wrong class (a box of another class on it at IoU >= 0.5), a low score
(a box of its class at IoU >= 0.5 below the threshold), a badly placed box (one of its class at 0.1-0.5) or
no box at all. AP@0.5 is also given at IoU 0.3, which forgives placement.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import numpy as np
from common import command_line, machine

from iqa.training.evaluate import AP_THRESHOLD, EVAL_MIN_PIXELS, evaluate
from iqa.training.store import FrameArrays, load_frames
from iqa.training.targets import ground_truth
from services.perception.learned.decode import box_iou
from services.perception.learned.detector import LearnedDetector
from services.perception.learned.weights import DEFAULT_WEIGHTS
from world.camera import pixel_scale
from world.vocabulary import OBJECT_CLASSES

FALSE_BINS = ("duplicate", "badly placed", "confusion", "background")
MISS_BINS = ("wrong class", "low score", "badly placed", "no box")


def _classify(kept: list, classes: np.ndarray, boxes: np.ndarray, difficult: np.ndarray) -> tuple[list, np.ndarray]:
    """Per kept prediction (best scored first) its bin ("hit", "difficult" or one of FALSE_BINS) and the other
    class it sat on (-1), matched greedily as the evaluation does; per instance whether it was found."""
    taken = np.zeros(len(classes), dtype=bool)
    out = []
    for p in kept:
        b = np.asarray(p.box)
        same = np.nonzero(classes == p.cls)[0]
        overlaps = box_iou(b, boxes[same]) if len(same) else np.zeros(0)
        free = overlaps.copy()
        free[taken[same] & ~difficult[same]] = -1.0
        if len(same) and free.max() >= 0.5:
            g = same[int(np.argmax(free))]
            out.append(("difficult" if difficult[g] else "hit", -1))
            taken[g] |= ~difficult[g]
            continue
        other = np.nonzero(classes != p.cls)[0]
        alien = box_iou(b, boxes[other]) if len(other) else np.zeros(0)
        if len(same) and overlaps.max() >= 0.5:
            out.append(("duplicate", -1))
        elif len(same) and overlaps.max() >= 0.1:
            out.append(("badly placed", -1))
        elif len(other) and alien.max() >= 0.3:
            out.append(("confusion", int(classes[other[int(np.argmax(alien))]])))
        else:
            out.append(("background", -1))
    return out, taken


def _miss(c: int, b: np.ndarray, pred: list, thr: float) -> str:
    """Why a counted instance was not found (MISS_BINS)."""
    def hits(boxes: list, iou: float) -> bool:
        return any(box_iou(np.asarray(p.box), b[None])[0] >= iou for p in boxes)

    if hits([p for p in pred if p.cls != c and p.score >= thr], 0.5):
        return "wrong class"
    own = [p for p in pred if p.cls == c]
    if hits(own, 0.5):
        return "low score"
    return "badly placed" if hits(own, 0.1) else "no box"


def _replay(preds: list) -> Callable[..., object]:
    """A predict function that hands back stored predictions in order."""
    stored = iter(preds)
    return lambda *_: next(stored)


def tally(det: LearnedDetector, frames_dir: Path, split: str, limit: int | None) -> dict[str, object]:
    """Bins of false positives and misses per class, confusions by class pair, AP at IoU 0.5 and 0.3."""
    data = load_frames(frames_dir, split)
    if limit is not None:
        data = FrameArrays(data.color[:limit], data.depth[:limit], data.labels[:limit])
    thr = det.score_threshold
    false = {c: Counter() for c in OBJECT_CLASSES}
    missed = {c: Counter() for c in OBJECT_CLASSES}
    pairs: Counter[str] = Counter()
    preds = []
    for i in range(len(data)):
        pred = det.predict(data.color[i], data.depth[i], AP_THRESHOLD)
        preds.append(pred)
        gt = ground_truth(data.labels[i])
        difficult = gt.pixels / pixel_scale(data.labels[i].shape) < EVAL_MIN_PIXELS
        kept = sorted((p for p in pred.boxes if p.score >= thr), key=lambda q: -q.score)
        bins, taken = _classify(kept, gt.classes, gt.boxes, difficult)
        for p, (kind, on) in zip(kept, bins, strict=True):
            if kind in FALSE_BINS:
                false[OBJECT_CLASSES[p.cls]][kind] += 1
            if on >= 0:
                pairs[f"{OBJECT_CLASSES[on]} read as {OBJECT_CLASSES[p.cls]}"] += 1
        for g in np.nonzero(~difficult & ~taken)[0]:
            missed[OBJECT_CLASSES[int(gt.classes[g])]][_miss(int(gt.classes[g]), gt.boxes[g], pred.boxes, thr)] += 1
    ap = {iou: evaluate(_replay(preds), data, thr, iou=iou).ap for iou in (0.5, 0.3)}
    return {"frames": len(data), "score_threshold": thr, "ap50": ap[0.5], "ap30": ap[0.3],
            "false": {c: dict(v) for c, v in false.items()}, "missed": {c: dict(v) for c, v in missed.items()},
            "confusions": dict(pairs.most_common())}


def main() -> None:
    """Print the bins as a Markdown table (or JSON)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS)
    ap.add_argument("--frames", type=Path, default=Path("data/detector/frames-hires-sim"))
    ap.add_argument("--split", default="val")
    ap.add_argument("--limit", type=int, default=None, help="first N frames only")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    out = tally(LearnedDetector.load(a.weights, threads=1), a.frames, a.split, a.limit)
    out["command"], out["machine"] = command_line(), machine()
    if a.json:
        print(json.dumps(out, indent=1))
        return
    print(f"{out['frames']} frames, score >= {out['score_threshold']:g}; {out['command']}")
    print("| class | AP@0.5 | AP@0.3 | false: " + " / ".join(FALSE_BINS) + " | missed: " + " / ".join(MISS_BINS) + " |")
    print("|---|---|---|---|---|")
    for c in OBJECT_CLASSES:
        f = " / ".join(str(out["false"][c].get(b, 0)) for b in FALSE_BINS)
        m = " / ".join(str(out["missed"][c].get(b, 0)) for b in MISS_BINS)
        print(f"| {c} | {out['ap50'][c]:.3f} | {out['ap30'][c]:.3f} | {f} | {m} |")
    means = [np.nanmean(list(out[k].values())) for k in ("ap50", "ap30")]
    print(f"mAP@0.5 {means[0]:.3f}, at IoU 0.3 {means[1]:.3f}")
    top = list(out["confusions"].items())[:12]
    print("confusions (true read as predicted):", ", ".join(f"{k} {v}" for k, v in top))


if __name__ == "__main__":
    main()
