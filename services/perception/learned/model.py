"""A small YOLO-style single-stage detector with a semantic segmentation head (torch, CPU).

Backbone (after an optional stride-2 pre-stem for a camera at twice the trunk's resolution): strided
3x3 convolutions with CSP blocks down to stride 16, an SPPF block; neck: a top-down
path (FPN) back to stride 4, optionally on to stride 2 for thin and tiny objects (there, optionally, with the
pre-stem's features cell by cell: the edges of thin objects at the camera's own resolution). Box heads on the
finest grid, anchor-free and decoupled as in YOLOX/YOLOv8: per cell and object class a score, per cell
a box as distances to its left, top, right and bottom edges; and a per-pixel class map over objects
and receptacles (from the stride-4 grid, upsampled), which gives each box the pixels that belong to it
and gives receptacles their extent.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn import functional as F

MODEL_VERSION = 1
STRIDE = 4  # default stride of the box heads
SEG_STRIDE = 4  # stride of the pixel class head
HEAD_STRIDES = (2, 4)
INPUT_SCALES = (1, 2)
INPUT_MULTIPLE = 16  # input height and width are padded to a multiple of this (times the input scale)


@dataclass(frozen=True)
class ModelConfig:
    """Sizes of the network; stored with its weights."""

    in_channels: int = 4  # RGB and depth
    num_classes: int = 13  # object classes (boxes)
    num_seg_classes: int = 21  # background, objects and receptacles (pixels)
    width: int = 16  # channels of the stem; stages use 2x, 4x, 8x
    stride: int = STRIDE  # grid of the box heads in trunk pixels: 4, or 2 for thin and tiny objects
    input_scale: int = 1  # 2: a stride-2 pre-stem takes a camera at twice the trunk's resolution
    detail: bool = False  # the stride-2 grid also takes the pre-stem's features (space to depth)
    head_depth: int = 1  # 3x3 convolutions of each box head branch; those after the first are residual

    def __post_init__(self) -> None:
        if self.stride not in HEAD_STRIDES:
            raise ValueError(f"head stride must be one of {HEAD_STRIDES}, got {self.stride}")
        if self.input_scale not in INPUT_SCALES:
            raise ValueError(f"input scale must be one of {INPUT_SCALES}, got {self.input_scale}")
        if self.detail and (self.stride, self.input_scale) != (2, 2):
            raise ValueError("detail features need the stride-2 grid and the pre-stem (stride 2, input scale 2)")
        if self.head_depth < 1:
            raise ValueError(f"head depth must be at least 1, got {self.head_depth}")

    @property
    def head_stride(self) -> int:
        """Input pixels per cell of the box heads' grid."""
        return self.stride * self.input_scale

    @property
    def seg_stride(self) -> int:
        """Input pixels per cell of the pixel class head's grid."""
        return SEG_STRIDE * self.input_scale

    @property
    def input_multiple(self) -> int:
        """Input height and width are padded to a multiple of this."""
        return INPUT_MULTIPLE * self.input_scale

    def to_dict(self) -> dict[str, int]:
        """Plain dict for a checkpoint."""
        return asdict(self)


class ConvBNAct(nn.Sequential):
    """Convolution, batch norm, SiLU."""

    def __init__(self, c_in: int, c_out: int, k: int = 3, s: int = 1) -> None:
        super().__init__(nn.Conv2d(c_in, c_out, k, s, k // 2, bias=False), nn.BatchNorm2d(c_out), nn.SiLU(inplace=True))


class Bottleneck(nn.Module):
    """Two 3x3 convolutions with a residual connection."""

    def __init__(self, c: int) -> None:
        super().__init__()
        self.body = nn.Sequential(ConvBNAct(c, c, 3), ConvBNAct(c, c, 3))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x + body(x)."""
        return x + self.body(x)


class CSP(nn.Module):
    """Cross-stage partial block: half the channels through a bottleneck, then both halves fused."""

    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        h = c_out // 2
        self.split = ConvBNAct(c_in, 2 * h, 1)
        self.block = Bottleneck(h)
        self.fuse = ConvBNAct(3 * h, c_out, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Split, transform one half, concatenate, fuse."""
        a, b = self.split(x).chunk(2, dim=1)
        return self.fuse(torch.cat([a, b, self.block(b)], dim=1))


class SPPF(nn.Module):
    """Spatial pyramid pooling (fast): max pools of growing reach, concatenated."""

    def __init__(self, c: int) -> None:
        super().__init__()
        self.reduce = ConvBNAct(c, c // 2, 1)
        self.fuse = ConvBNAct(2 * c, c, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Three chained 5x5 max pools over reduced features."""
        y0 = self.reduce(x)
        y1 = F.max_pool2d(y0, 5, 1, 2)
        y2 = F.max_pool2d(y1, 5, 1, 2)
        y3 = F.max_pool2d(y2, 5, 1, 2)
        return self.fuse(torch.cat([y0, y1, y2, y3], dim=1))


class Refine(nn.Module):
    """A residual 3x3 convolution that starts as the identity (its batch norm's scale at zero)."""

    def __init__(self, c: int) -> None:
        super().__init__()
        self.body = ConvBNAct(c, c, 3)
        nn.init.zeros_(self.body[1].weight)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x + body(x)."""
        return x + self.body(x)


def _head(c: int, out: int, depth: int = 1) -> nn.Sequential:
    """A 3x3 feature convolution, `depth - 1` residual ones, and a 1x1 prediction (keys "0", "r1".., "1")."""
    refine = [(f"r{i}", Refine(c)) for i in range(1, depth)]
    return nn.Sequential(OrderedDict([("0", ConvBNAct(c, c, 3)), *refine, ("1", nn.Conv2d(c, out, 1))]))


class DetectorNet(nn.Module):
    """Image (B,C,H,W) in; class scores and box distances on the head grid, pixel class logits on the seg grid out."""

    def __init__(self, config: ModelConfig = ModelConfig()) -> None:
        super().__init__()
        self.config = config
        w = config.width
        self.pre = ConvBNAct(config.in_channels, w, 3, 2) if config.input_scale == 2 else None
        self.stem = ConvBNAct(w if self.pre is not None else config.in_channels, w, 3, 2)
        self.stage4 = nn.Sequential(ConvBNAct(w, 2 * w, 3, 2), CSP(2 * w, 2 * w))
        self.stage8 = nn.Sequential(ConvBNAct(2 * w, 4 * w, 3, 2), CSP(4 * w, 4 * w))
        self.stage16 = nn.Sequential(ConvBNAct(4 * w, 8 * w, 3, 2), CSP(8 * w, 8 * w), SPPF(8 * w))
        self.top8 = CSP(12 * w, 4 * w)
        self.top4 = CSP(6 * w, 3 * w)
        detail = 4 * w if config.detail else 0  # the pre-stem's w channels of 2x2 pixels per cell
        self.top2 = CSP(4 * w + detail, 2 * w) if config.stride == 2 else None
        c_head = 2 * w if config.stride == 2 else 3 * w
        self.cls = _head(c_head, config.num_classes, config.head_depth)
        self.box = _head(c_head, 4, config.head_depth)
        self.seg = _head(3 * w, config.num_seg_classes)
        prior = 0.01  # initial object score, so that the focal loss starts stable
        nn.init.constant_(self.cls[-1].bias, float(torch.log(torch.tensor(prior / (1 - prior)))))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Class logits and box distances (input pixels) on the head grid; pixel class logits on the seg grid."""
        c1 = x if self.pre is None else self.pre(x)
        c2 = self.stem(c1)
        c4 = self.stage4(c2)
        c8 = self.stage8(c4)
        c16 = self.stage16(c8)
        p8 = self.top8(torch.cat([F.interpolate(c16, scale_factor=2.0, mode="nearest"), c8], dim=1))
        p4 = self.top4(torch.cat([F.interpolate(p8, scale_factor=2.0, mode="nearest"), c4], dim=1))
        fine = p4
        if self.top2 is not None:
            parts = [F.interpolate(p4, scale_factor=2.0, mode="nearest"), c2]
            fine = self.top2(torch.cat(parts + [F.pixel_unshuffle(c1, 2)] if self.config.detail else parts, dim=1))
        distances = F.softplus(self.box(fine)) * self.config.head_stride
        return self.cls(fine), distances, self.seg(p4)


def padded_size(height: int, width: int, m: int = INPUT_MULTIPLE) -> tuple[int, int]:
    """Input size after padding to a multiple `m` (the network's `input_multiple`)."""
    return -(-height // m) * m, -(-width // m) * m
