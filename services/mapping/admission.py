"""What mapping takes from the bus: each scan and camera frame is checked before it can touch the maps.

A refused sample is counted by reason and dropped; nothing hostile but well formed (a NaN, a stamp far in the
future, an unknown laser, a flood of pairs that never complete) reaches the core or grows a buffer.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Iterable
from typing import Any

import numpy as np

MAX_RANGES = 8192  # readings in one scan: the lasers have 1440


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def scan_refusal(msg: Any, lasers: Iterable[str]) -> str | None:
    """Why a sensor_msgs/LaserScan is refused, or None (ranges may hold inf and NaN: no return)."""
    if msg.header.frame_id not in set(lasers):
        return "unknown laser frame"
    if not _finite(msg.angle_min, msg.angle_increment, msg.range_max) or msg.range_max <= 0:
        return "scan geometry not finite"
    if not 0 < len(msg.ranges) <= MAX_RANGES:
        return "scan size"
    return None


def _pose_finite(pose: Any) -> bool:
    p, q = pose.position, pose.orientation
    norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
    return _finite(p.x, p.y, p.z, q.x, q.y, q.z, q.w) and abs(norm - 1.0) < 1e-3


def detections_refusal(msg: Any, num_classes: int) -> str | None:
    """Why an iqa_msgs/Detections is refused, or None."""
    if not _pose_finite(msg.camera_pose):
        return "camera pose not finite or not a rotation"
    for d in msg.detections:
        if not 0 <= d.class_id < num_classes:
            return "unknown class"
        if not (_finite(d.score, d.position.x, d.position.y, d.position.z, d.extent.x, d.extent.y, d.extent.z)
                and 0.0 <= d.score <= 1.0):
            return "detection not finite or score outside [0, 1]"
    return None


def depth_refusal(msg: Any, expected: tuple[int, int] | None) -> str | None:
    """Why a depth image is refused, or None (its pixels are checked where they are read)."""
    if expected is not None and (msg.height, msg.width) != expected:
        return "depth image size"
    return None


class ScanPairs:
    """Scans of the lasers, paired by stamp; a pair that never completes is used alone, and at most `pending`
    stamps wait. Each set comes in the lasers' order, whatever order its scans arrived in (the merged cloud's
    point order steers kiss-icp's voxel sampling, so arrival order would make odometry depend on timing)."""

    def __init__(self, lasers: Iterable[str], pending: int) -> None:
        self.lasers = tuple(lasers)
        self.pending = pending
        self._waiting: OrderedDict[float, dict[str, Any]] = OrderedDict()

    def __len__(self) -> int:
        return len(self._waiting)

    def clear(self) -> None:
        """Forget every waiting scan (a new task)."""
        self._waiting.clear()

    def add(self, t: float, frame: str, scan: Any) -> list[tuple[float, dict[str, Any]]]:
        """Add one scan; the scan sets ready to integrate, oldest first."""
        self._waiting.setdefault(t, {})[frame] = scan
        ready: list[tuple[float, dict[str, Any]]] = []
        if len(self._waiting[t]) == len(self.lasers):
            parts = self._waiting.pop(t)
            ready += [(old, self._waiting.pop(old)) for old in sorted(s for s in self._waiting if s < t)]
            ready.append((t, parts))
        while len(self._waiting) > self.pending:  # the oldest lost its partner: use what came alone
            oldest = min(self._waiting)
            ready.append((oldest, self._waiting.pop(oldest)))
        return [(stamp, self._in_order(parts)) for stamp, parts in sorted(ready, key=lambda item: item[0])]

    def _in_order(self, parts: dict[str, Any]) -> dict[str, Any]:
        """The scans of one stamp in the lasers' order."""
        return {laser: parts[laser] for laser in self.lasers if laser in parts}


def finite_depth(depth: np.ndarray) -> np.ndarray:
    """Depth with non-finite and negative pixels as 0 (no return)."""
    return np.where(np.isfinite(depth) & (depth > 0), depth, 0.0).astype(np.float32)
