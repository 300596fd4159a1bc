"""A minimal transform tree fed by /tf and /tf_static messages, with a short history per moving link."""

from __future__ import annotations

import bisect
import math
import threading
from typing import Any

import numpy as np

from bus.rosmsg import to_seconds, transform_matrix

EPS = 1e-6
HISTORY_SECONDS = 20.0  # of stamps kept per moving link: more than any consumer lags behind the sim
MAX_FRAMES = 256  # links kept: the robot has a few dozen; a flood of new frame names is refused beyond this


class _Edge:
    """One parent->child link: its transforms by stamp, oldest first (a static link has one, at +inf)."""

    __slots__ = ("parent", "stamps", "static", "transforms")

    def __init__(self, parent: str, static: bool) -> None:
        self.parent = parent
        self.static = static
        self.stamps: list[float] = []
        self.transforms: list[np.ndarray] = []

    def add(self, T: np.ndarray, stamp: float) -> None:
        """Append a transform; an older stamp than the last (the sim was reset) starts over."""
        if not math.isfinite(stamp) or (self.stamps and stamp < self.stamps[-1] - EPS):
            self.stamps, self.transforms = [], []
        if self.stamps and abs(stamp - self.stamps[-1]) <= EPS:
            self.transforms[-1] = T
            return
        self.stamps.append(stamp)
        self.transforms.append(T)
        cut = bisect.bisect_left(self.stamps, stamp - HISTORY_SECONDS)
        if cut:
            del self.stamps[:cut], self.transforms[:cut]

    def at(self, t: float | None) -> np.ndarray | None:
        """The transform at stamp t (the last one not after it; None if none has reached t yet), or the newest."""
        if t is None or math.isinf(self.stamps[-1]):
            return self.transforms[-1]
        if self.stamps[-1] < t - EPS:
            return None
        i = bisect.bisect_right(self.stamps, t + EPS) - 1
        return self.transforms[max(i, 0)]


class TfBuffer:
    """Parent->child transforms with their stamps; chains them to any ancestor, newest or at a stamp."""

    def __init__(self, max_frames: int = MAX_FRAMES) -> None:
        self._edges: dict[str, _Edge] = {}
        self._lock = threading.Lock()
        self.max_frames = max_frames
        self.refused = 0  # transforms dropped: a new frame beyond the bound, or not finite

    def add_message(self, msg: Any, static: bool = False) -> None:
        """Store every finite transform of a tf2_msgs/TFMessage (static ones never age); count what is refused."""
        with self._lock:
            for ts in msg.transforms:
                stamp = math.inf if static else to_seconds(ts.header.stamp)
                try:
                    T = transform_matrix(ts)
                except ValueError:  # a zero quaternion
                    T = np.full((4, 4), np.nan)
                known = self._edges.get(ts.child_frame_id)
                if not np.isfinite(T).all() or (known is None and len(self._edges) >= self.max_frames):
                    self.refused += 1
                    continue
                if known is not None and (known.parent != ts.header.frame_id or known.static != static):
                    self.refused += 1  # the robot's tree is fixed: a link never changes its parent or kind
                    continue
                edge = self._edges.setdefault(ts.child_frame_id, _Edge(ts.header.frame_id, static))
                edge.add(T, stamp)

    def newest_stamp(self, child: str) -> float | None:
        """The stamp of the newest transform of `child`'s link (inf if static; None if unknown)."""
        with self._lock:
            edge = self._edges.get(child)
            return None if edge is None else edge.stamps[-1]

    def edges(self) -> dict[str, tuple[str, np.ndarray]]:
        """A copy of child -> (parent, newest T_parent_child)."""
        with self._lock:
            return {c: (e.parent, e.transforms[-1]) for c, e in self._edges.items()}

    def lookup(self, target: str, frame: str, at: float | None = None) -> np.ndarray | None:
        """T_target_frame if `target` is an ancestor of `frame` (or equal), from the newest transforms or, with
        `at`, from each moving link's transform at that stamp; None if not connected or a link has not reached it."""
        T = np.eye(4)
        seen = set()
        with self._lock:
            while frame != target:
                if frame in seen or frame not in self._edges:
                    return None
                seen.add(frame)
                edge = self._edges[frame]
                T_pf = edge.at(at)
                if T_pf is None:
                    return None
                T = T_pf @ T
                frame = edge.parent
        return T
