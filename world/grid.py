"""Planar grids in the map frame, with the cell convention of nav_msgs/OccupancyGrid.

Cell (row r, col c) covers x in [origin_x + c*res, origin_x + (c+1)*res) and y likewise with r;
arrays are indexed [row, col] = [y, x], row 0 at the origin (the grid's bottom edge).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GridSpec:
    """Origin (map frame, metres), cell size and shape of a grid."""

    origin_x: float
    origin_y: float
    resolution: float
    width: int  # columns (x)
    height: int  # rows (y)

    @classmethod
    def covering(cls, x0: float, y0: float, x1: float, y1: float, resolution: float) -> GridSpec:
        """The smallest grid of this resolution covering [x0, x1] x [y0, y1]."""
        w = int(np.ceil((x1 - x0) / resolution - 1e-9))
        h = int(np.ceil((y1 - y0) / resolution - 1e-9))
        return cls(x0, y0, resolution, max(w, 1), max(h, 1))

    @property
    def shape(self) -> tuple[int, int]:
        """Array shape (rows, cols)."""
        return self.height, self.width

    def cells_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rows, cols, inside) of map points (N, 2); rows/cols are clipped where not inside."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        c = np.floor((xy[:, 0] - self.origin_x) / self.resolution).astype(np.int64)
        r = np.floor((xy[:, 1] - self.origin_y) / self.resolution).astype(np.int64)
        inside = (c >= 0) & (c < self.width) & (r >= 0) & (r < self.height)
        return np.clip(r, 0, self.height - 1), np.clip(c, 0, self.width - 1), inside

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of one map point, clipped to the grid: `cells_of` for a single point, without the arrays
        (the same float64 arithmetic, so the same cell)."""
        c = math.floor((float(x) - self.origin_x) / self.resolution)
        r = math.floor((float(y) - self.origin_y) / self.resolution)
        return min(max(r, 0), self.height - 1), min(max(c, 0), self.width - 1)

    def centers(self) -> tuple[np.ndarray, np.ndarray]:
        """Map x and y of every cell center, each of shape (rows, cols)."""
        xs = self.origin_x + (np.arange(self.width) + 0.5) * self.resolution
        ys = self.origin_y + (np.arange(self.height) + 0.5) * self.resolution
        return np.meshgrid(xs, ys)

    def center_of(self, row: int, col: int) -> tuple[float, float]:
        """Map coordinates of one cell's center."""
        return (self.origin_x + (col + 0.5) * self.resolution, self.origin_y + (row + 0.5) * self.resolution)
