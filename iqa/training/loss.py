"""Training loss: focal loss on cell class scores, GIoU on positive cells' boxes, cross-entropy on pixel classes.

With `iou_aware` the score target of a positive cell is the IoU of its own box with the true one (a quality
focal loss, as in GFL/YOLOv8): a cell scores as high as its box fits, so that the best-placed of an
object's boxes ranks first and a badly placed box ranks below a well placed one of another object.
"""

from __future__ import annotations

import torch
from torch.nn import functional as F

from iqa.training.targets import IGNORE
from services.perception.learned.decode import boxes_from_distances

FOCAL_ALPHA = 0.25
FOCAL_GAMMA = 2.0
BOX_WEIGHT = 2.0
SEG_WEIGHT = 1.0
SEG_LOSS_SHARE = 2  # the seg loss scores labels on a grid this many times finer than the seg head's


def _overlap(a: torch.Tensor, b: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Intersection and union areas of matching (N,4) boxes."""
    iw = (torch.minimum(a[:, 2], b[:, 2]) - torch.maximum(a[:, 0], b[:, 0])).clamp(min=0)
    ih = (torch.minimum(a[:, 3], b[:, 3]) - torch.maximum(a[:, 1], b[:, 1])).clamp(min=0)
    inter = iw * ih
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    return inter, area_a + area_b - inter + 1e-7


def iou(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """IoU of matching (N,4) boxes."""
    inter, union = _overlap(a, b)
    return inter / union


def giou(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Generalised IoU of matching (N,4) boxes."""
    inter, union = _overlap(a, b)
    ew = torch.maximum(a[:, 2], b[:, 2]) - torch.minimum(a[:, 0], b[:, 0])
    eh = torch.maximum(a[:, 3], b[:, 3]) - torch.minimum(a[:, 1], b[:, 1])
    enclose = ew * eh + 1e-7
    return inter / union - (enclose - union) / enclose


def focal_loss(logits: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """Sum of the sigmoid focal loss over all elements; targets in [0, 1] (soft ones as the quality focal loss:
    modulated by |target - p|, positives weighted by alpha)."""
    p = torch.sigmoid(logits)
    ce = F.binary_cross_entropy_with_logits(logits, targets, reduction="none")
    alpha = torch.where(targets > 0, FOCAL_ALPHA, 1 - FOCAL_ALPHA)
    return (alpha * ce * (targets - p).abs() ** FOCAL_GAMMA).sum()


def detection_loss(outputs: tuple[torch.Tensor, torch.Tensor, torch.Tensor], cell_cls: torch.Tensor,
                   cell_box: torch.Tensor, pixels: torch.Tensor, iou_aware: bool = False) -> dict[str, torch.Tensor]:
    """Loss terms and their weighted total for a batch (targets from `targets.cell_targets`, `pixel_classes`)."""
    cls_logits, distances, seg_logits = outputs
    stride = pixels.shape[-1] // cls_logits.shape[-1]
    pos = cell_cls >= 0
    n_pos = max(int(pos.sum()), 1)
    target = torch.zeros_like(cls_logits)
    b, i, j = torch.nonzero(pos, as_tuple=True)
    if pos.any():
        placed = boxes_from_distances(distances, stride)[pos]
        box = (1.0 - giou(placed, cell_box[pos])).sum() / n_pos
        target[b, cell_cls[pos], i, j] = iou(placed.detach(), cell_box[pos]).clamp(0.01, 1.0) if iou_aware else 1.0
    else:
        box = distances.sum() * 0.0
    cls = focal_loss(cls_logits, target) / n_pos
    # pixel classes scored at half the seg grid's stride (every other or every fourth pixel's label)
    seg_stride = pixels.shape[-1] // seg_logits.shape[-1]
    step = seg_stride // SEG_LOSS_SHARE
    seg_half = F.interpolate(seg_logits, scale_factor=float(SEG_LOSS_SHARE), mode="bilinear", align_corners=False)
    half = pixels[:, step // 2::step, step // 2::step]
    seg = F.cross_entropy(seg_half, half.long(), ignore_index=IGNORE)
    total = cls + BOX_WEIGHT * box + SEG_WEIGHT * seg
    return {"total": total, "cls": cls.detach(), "box": box.detach(), "seg": seg.detach()}
