"""A minimal transform tree fed by /tf and /tf_static messages."""

from __future__ import annotations

import math
import threading
from typing import Any

import numpy as np

from iqa.rosmsg import to_seconds, transform_matrix


class TfBuffer:
    """Latest parent->child transforms with their stamps; chains them to any ancestor."""

    def __init__(self) -> None:
        self._edges: dict[str, tuple[str, np.ndarray, float]] = {}
        self._lock = threading.Lock()

    def add_message(self, msg: Any, static: bool = False) -> None:
        """Store every transform of a tf2_msgs/TFMessage (static ones never age)."""
        with self._lock:
            for ts in msg.transforms:
                stamp = math.inf if static else to_seconds(ts.header.stamp)
                self._edges[ts.child_frame_id] = (ts.header.frame_id, transform_matrix(ts), stamp)

    def edges(self) -> dict[str, tuple[str, np.ndarray]]:
        """A copy of child -> (parent, T_parent_child)."""
        with self._lock:
            return {c: (p, T) for c, (p, T, _) in self._edges.items()}

    def lookup(self, target: str, frame: str, not_before: float | None = None) -> np.ndarray | None:
        """T_target_frame if `target` is an ancestor of `frame` (or equal); None if not connected or, with
        `not_before`, if a moving link of the chain is older than that stamp."""
        T = np.eye(4)
        seen = set()
        with self._lock:
            while frame != target:
                if frame in seen or frame not in self._edges:
                    return None
                seen.add(frame)
                parent, T_pf, stamp = self._edges[frame]
                if not_before is not None and stamp < not_before - 1e-6:
                    return None
                T = T_pf @ T
                frame = parent
        return T
