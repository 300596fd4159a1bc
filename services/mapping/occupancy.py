"""Log-odds occupancy grid from planar laser scans, in the map frame of a GridSpec.

The scan's free space is the polygon through the laser and each ray's free end, in beam order
(filled with OpenCV, which also covers the thin wedges between neighbouring rays far out); each
ray marks its endpoint cell occupied if it hit something within range; rays with no hit (+inf, or at or
past range_max) mark free space up to range_max and no endpoint; -inf (nearer than the
sensor's minimum) and NaN rays are ignored. Within one scan a cell that holds a hit is not
also marked free. Cells never touched by a ray are unknown.
"""

from __future__ import annotations

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy import ndimage

from world.grid import GridSpec

SHIFT = 8  # fractional bits of the polygon's vertices for OpenCV (1/256 cell)


def logit(p: float) -> float:
    """Log-odds of a probability."""
    return float(np.log(p / (1.0 - p)))


class OccupancySettings(BaseModel):
    """Inverse sensor model and thresholds of the occupancy grid."""

    model_config = ConfigDict(extra="forbid")
    p_hit: float = Field(0.7, gt=0.5, lt=1.0, description="occupancy probability of a hit cell")
    p_miss: float = Field(0.4, gt=0.0, lt=0.5, description="occupancy probability of a crossed cell")
    p_min: float = Field(0.12, gt=0.0, lt=0.5, description="clamp: lowest probability a cell can reach")
    p_max: float = Field(0.97, gt=0.5, lt=1.0, description="clamp: highest probability a cell can reach")
    occupied_threshold: float = Field(0.65, gt=0.5, lt=1.0, description="one hit (p_hit) makes a cell occupied")
    free_threshold: float = Field(0.45, gt=0.0, lt=0.5, description="one miss (p_miss) makes a cell free")


class OccupancyGrid2D:
    """A log-odds occupancy grid; arrays are [row, col] = [y, x] as in GridSpec."""

    def __init__(self, spec: GridSpec, settings: OccupancySettings | None = None) -> None:
        self.spec = spec
        self.settings = settings or OccupancySettings()
        s = self.settings
        self.l_hit, self.l_miss = logit(s.p_hit), logit(s.p_miss)
        self.l_min, self.l_max = logit(s.p_min), logit(s.p_max)
        self.log_odds = np.zeros(spec.shape, dtype=np.float32)
        self.known = np.zeros(spec.shape, dtype=bool)
        self._corners = np.array([[spec.origin_x, spec.origin_y],
                                  [spec.origin_x + spec.width * spec.resolution, spec.origin_y],
                                  [spec.origin_x, spec.origin_y + spec.height * spec.resolution],
                                  [spec.origin_x + spec.width * spec.resolution,
                                   spec.origin_y + spec.height * spec.resolution]])

    def reset(self) -> None:
        """Forget everything: all cells unknown."""
        self.log_odds.fill(0.0)
        self.known.fill(False)

    # ------------------------------------------------------------------ integration

    def integrate(self, T_map_laser: np.ndarray, ranges: np.ndarray, angles: np.ndarray, range_max: float) -> None:
        """Update the grid with one scan taken from a laser pose (4x4, map frame)."""
        origin, dirs = self._ray_geometry(T_map_laser, angles)
        r = np.asarray(ranges, dtype=np.float64).reshape(-1)
        if r.size != len(dirs):
            raise ValueError(f"{r.size} ranges for {len(dirs)} angles")
        hit = np.isfinite(r) & (r < range_max)
        no_return = (r == np.inf) | (np.isfinite(r) & (r >= range_max))
        free_len = np.where(hit, r, np.where(no_return, range_max, 0.0))
        free_len = np.minimum(free_len, self._reach(origin))
        hit_idx = self._flat_cells(origin + dirs[hit] * r[hit, None])
        self._update(self._free_mask(origin, dirs, free_len), hit_idx)

    def _ray_geometry(self, T_map_laser: np.ndarray, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Laser origin (2,) and the beams' directions (N,2) in the map, projected on the plane."""
        T = np.asarray(T_map_laser, dtype=np.float64)
        a = np.asarray(angles, dtype=np.float64).reshape(-1)
        dirs = np.cos(a)[:, None] * T[:2, 0] + np.sin(a)[:, None] * T[:2, 1]
        return T[:2, 3].copy(), dirs

    def _reach(self, origin: np.ndarray) -> float:
        """Distance from a point to the farthest grid corner: no ray needs sampling past it."""
        return float(np.max(np.linalg.norm(self._corners - origin, axis=1)))

    def _free_mask(self, origin: np.ndarray, dirs: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """(H,W) cells whose centers lie in the polygon through the laser origin and each ray's free end."""
        spec = self.spec
        mask = np.zeros(spec.shape, dtype=np.uint8)
        if not np.any(lengths > 0):
            return mask.view(bool)
        pts = np.vstack([origin, origin + dirs * lengths[:, None]])  # ignored rays (length 0) fold to the origin
        pixels = (pts - (spec.origin_x, spec.origin_y)) / spec.resolution - 0.5  # cell centers at integers
        polygon = np.rint(pixels * (1 << SHIFT)).astype(np.int32)
        cv2.fillPoly(mask, [polygon], 1, lineType=cv2.LINE_8, shift=SHIFT)
        return mask.view(bool)

    def _flat_cells(self, xy: np.ndarray) -> np.ndarray:
        """Flat indices of the cells holding the points that fall inside the grid."""
        rows, cols, inside = self.spec.cells_of(xy)
        return rows[inside] * self.spec.width + cols[inside]

    def _update(self, free_mask: np.ndarray, hit_idx: np.ndarray) -> None:
        """Apply one scan's evidence: each cell once, hits winning over misses."""
        hits = np.zeros(self.log_odds.size, dtype=bool)
        hits[hit_idx] = True
        free = free_mask.reshape(-1) & ~hits
        L, known = self.log_odds.reshape(-1), self.known.reshape(-1)
        L[free] += self.l_miss
        L[hits] += self.l_hit
        np.clip(L, self.l_min, self.l_max, out=L)
        known |= free | hits

    # ------------------------------------------------------------------ queries

    def probabilities(self) -> np.ndarray:
        """(H,W) occupancy probability in [0, 1]; 0.5 where unknown."""
        return 1.0 / (1.0 + np.exp(-self.log_odds.astype(np.float64)))

    def to_msg_data(self) -> np.ndarray:
        """nav_msgs/OccupancyGrid data: int8 (H*W,), row-major from the origin, -1 unknown, else 0..100."""
        p = np.rint(self.probabilities() * 100.0).astype(np.int8)
        p[~self.known] = -1
        return p.reshape(-1)

    def occupied(self, threshold: float | None = None) -> np.ndarray:
        """(H,W) cells whose probability exceeds the threshold (default: the settings')."""
        th = self.settings.occupied_threshold if threshold is None else threshold
        return self.known & (self.probabilities() > th)

    def free(self, threshold: float | None = None) -> np.ndarray:
        """(H,W) observed cells whose probability is below the threshold (default: the settings')."""
        th = self.settings.free_threshold if threshold is None else threshold
        return self.known & (self.probabilities() < th)

    def unknown(self) -> np.ndarray:
        """(H,W) cells no ray has touched."""
        return ~self.known

    def inflated_free(self, radius: float, unknown_is_obstacle: bool = False) -> np.ndarray:
        """(H,W) free cells whose centre is farther than radius from every occupied (or unknown) cell."""
        blocked = self.occupied()
        if unknown_is_obstacle:
            blocked = blocked | ~self.known
        if not blocked.any():
            return self.free()
        clearance = ndimage.distance_transform_edt(~blocked) * self.spec.resolution
        return self.free() & (clearance > radius)
