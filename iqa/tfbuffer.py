"""A minimal transform tree fed by /tf and /tf_static messages."""

from __future__ import annotations

import threading
from typing import Any

import numpy as np

from iqa.rosmsg import transform_matrix


class TfBuffer:
    """Latest parent->child transforms; chains them to any ancestor."""

    def __init__(self) -> None:
        self._edges: dict[str, tuple[str, np.ndarray]] = {}
        self._lock = threading.Lock()

    def add_message(self, msg: Any) -> None:
        """Store every transform of a tf2_msgs/TFMessage."""
        with self._lock:
            for ts in msg.transforms:
                self._edges[ts.child_frame_id] = (ts.header.frame_id, transform_matrix(ts))

    def edges(self) -> dict[str, tuple[str, np.ndarray]]:
        """A copy of child -> (parent, T_parent_child)."""
        with self._lock:
            return dict(self._edges)

    def lookup(self, target: str, frame: str) -> np.ndarray | None:
        """T_target_frame if `target` is an ancestor of `frame` (or equal); None if not connected."""
        T = np.eye(4)
        seen = set()
        with self._lock:
            while frame != target:
                if frame in seen or frame not in self._edges:
                    return None
                seen.add(frame)
                parent, T_pf = self._edges[frame]
                T = T_pf @ T
                frame = parent
        return T
