"""Network outputs to boxes: score peaks on the grid, their boxes, per-class non-maximum suppression."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import torch


def cell_centers(gh: int, gw: int, stride: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(gh,gw) pixel coordinates u, v of the centers of a grid's cells."""
    v = (torch.arange(gh, dtype=torch.float32) + 0.5) * stride
    u = (torch.arange(gw, dtype=torch.float32) + 0.5) * stride
    return u[None, :].expand(gh, gw), v[:, None].expand(gh, gw)


def boxes_from_distances(distances: torch.Tensor, stride: int) -> torch.Tensor:
    """(B,4,gh,gw) left/top/right/bottom distances on a grid of `stride` to (B,gh,gw,4) boxes u0, v0, u1, v1."""
    u, v = cell_centers(distances.shape[2], distances.shape[3], stride)
    left, top, right, bottom = distances.unbind(1)
    return torch.stack([u - left, v - top, u + right, v + bottom], dim=-1)


@dataclass(frozen=True)
class BoxPrediction:
    """One predicted object box: class index (class id - 1), score, box u0, v0, u1, v1 in pixels."""

    cls: int
    score: float
    box: tuple[float, float, float, float]


def box_iou(box: np.ndarray, others: np.ndarray) -> np.ndarray:
    """IoU of one (4,) box with (N,4) boxes."""
    iw = np.clip(np.minimum(box[2], others[:, 2]) - np.maximum(box[0], others[:, 0]), 0, None)
    ih = np.clip(np.minimum(box[3], others[:, 3]) - np.maximum(box[1], others[:, 1]), 0, None)
    inter = iw * ih
    area = (box[2] - box[0]) * (box[3] - box[1])
    areas = (others[:, 2] - others[:, 0]) * (others[:, 3] - others[:, 1])
    return inter / np.maximum(area + areas - inter, 1e-9)


def nms(boxes: np.ndarray, scores: np.ndarray, iou: float) -> list[int]:
    """Indices kept by greedy non-maximum suppression, best first."""
    order = list(np.argsort(-scores))
    keep = []
    while order:
        i = order.pop(0)
        keep.append(int(i))
        if order:
            rest = np.array(order)
            order = [int(j) for j in rest[box_iou(boxes[i], boxes[rest]) < iou]]
    return keep


def peaks(scores: torch.Tensor) -> torch.Tensor:
    """Cells of (K,gh,gw) scores that are the maximum of their 3x3 neighbourhood in their class."""
    grid = scores.numpy()
    kernel = np.ones((3, 3), np.uint8)  # a dilation is a max filter (cv2's, not torch's: 20x faster on one core)
    return torch.from_numpy(np.stack([grid[k] == cv2.dilate(grid[k], kernel) for k in range(grid.shape[0])]))


def decode(cls_logits: torch.Tensor, distances: torch.Tensor, image_size: tuple[int, int], stride: int,
           score_threshold: float, iou: float = 0.5, max_boxes: int = 100) -> list[BoxPrediction]:
    """Boxes of one image's outputs ((K,gh,gw) logits, (4,gh,gw) distances on a grid of `stride`), clipped to (h, w)."""
    scores = torch.sigmoid(cls_logits)
    scores = torch.where(peaks(scores), scores, torch.zeros_like(scores)).flatten()
    n = int((scores >= score_threshold).sum())
    if n == 0:
        return []
    top = torch.topk(scores, min(n, max_boxes))
    gh, gw = cls_logits.shape[1:]
    cls = (top.indices // (gh * gw)).numpy()
    cell = (top.indices % (gh * gw)).numpy()
    boxes = boxes_from_distances(distances[None], stride)[0].reshape(-1, 4).numpy()[cell]
    h, w = image_size
    boxes = np.clip(boxes, 0.0, [w, h, w, h])
    conf = top.values.numpy()
    out = []
    for k in np.unique(cls):
        idx = np.nonzero(cls == k)[0]
        for i in nms(boxes[idx], conf[idx], iou):
            j = idx[i]
            out.append(BoxPrediction(int(k), float(conf[j]), tuple(float(v) for v in boxes[j])))
    return sorted(out, key=lambda p: -p.score)
