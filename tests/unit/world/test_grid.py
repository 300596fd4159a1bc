"""The map grid's cells: one point's cell is the cell the batch lookup gives it, edges and outside included."""

from __future__ import annotations

import numpy as np

from world.grid import GridSpec


def test_a_point_s_cell_is_the_batch_lookup_s_cell_everywhere() -> None:
    spec = GridSpec(-1.3, 0.7, 0.05, 37, 23)
    rng = np.random.default_rng(3)
    inside = rng.uniform([-1.3, 0.7], [-1.3 + 37 * 0.05, 0.7 + 23 * 0.05], size=(500, 2))
    outside = rng.uniform(-5.0, 5.0, size=(500, 2))
    edges = np.array([[-1.3 + k * 0.05, 0.7 + j * 0.05] for k in range(38) for j in (0, 11, 23)])  # cell borders
    points = np.vstack([inside, outside, edges, np.nextafter(edges, -np.inf)])
    rows, cols, _ = spec.cells_of(points)
    assert [spec.cell_of(x, y) for x, y in points] == list(zip(rows.tolist(), cols.tolist(), strict=True))
