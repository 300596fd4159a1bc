"""The network prepared for inference on a CPU core (kept apart from `model.py`: weights are tied to its hash)."""

from __future__ import annotations

import copy

import torch
from torch import nn
from torch.nn.utils.fusion import fuse_conv_bn_eval

from services.perception.learned.model import ConvBNAct, DetectorNet


def inference_copy(net: DetectorNet, bf16: bool = False) -> DetectorNet:
    """A copy of an eval-mode network for inference: batch norms folded into their convolutions, channels last.

    Same outputs to float rounding, ~10% faster on one CPU core; not for training (no batch norms left). With
    `bf16` its weights are bfloat16 (inputs must be too): faster where the CPU computes in bfloat16, outputs
    differ by bfloat16's rounding.
    """
    fast = copy.deepcopy(net).eval()
    for block in fast.modules():
        if isinstance(block, ConvBNAct) and isinstance(block[1], nn.BatchNorm2d):
            block[0] = fuse_conv_bn_eval(block[0], block[1])
            block[1] = nn.Identity()
    fast = fast.to(memory_format=torch.channels_last)
    return fast.to(torch.bfloat16) if bf16 else fast
