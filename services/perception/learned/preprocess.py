"""The network's input tensor of an RGB-D frame."""

from __future__ import annotations

import numpy as np

from services.perception.learned.model import INPUT_MULTIPLE, padded_size

DEPTH_SCALE = 3.0  # m: depth channel = depth / DEPTH_SCALE (0 where invalid)


def input_array(color: np.ndarray, depth: np.ndarray, multiple: int = INPUT_MULTIPLE) -> np.ndarray:
    """(4,Hp,Wp) float32 network input: normalised RGB and scaled depth, zero-padded to the input multiple."""
    h, w = depth.shape
    hp, wp = padded_size(h, w, multiple)
    out = np.zeros((4, hp, wp), dtype=np.float32)
    out[:3, :h, :w] = (np.moveaxis(color, -1, 0).astype(np.float32) / 255.0 - 0.5) / 0.25
    d = np.nan_to_num(np.asarray(depth, dtype=np.float32), nan=0.0)
    out[3, :h, :w] = np.clip(d / DEPTH_SCALE, 0.0, 2.0)
    return out
