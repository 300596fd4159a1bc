"""A* on an occupancy grid (8-connected, obstacles inflated by the robot's radius) and path smoothing."""

from __future__ import annotations

import heapq
import math

import numpy as np
from scipy import ndimage

from world.grid import GridSpec

SQRT2 = math.sqrt(2.0)
START_FREE = 0.2  # m: the robot's own surroundings count as free (it got there; it may stand in an inflation)
NEIGHBOURS = [(-1, 0, 1.0), (1, 0, 1.0), (0, -1, 1.0), (0, 1, 1.0),
              (-1, -1, SQRT2), (-1, 1, SQRT2), (1, -1, SQRT2), (1, 1, SQRT2)]


class NoPath(RuntimeError):
    """No collision-free path between two poses on the current grid."""


def traversable(occupied: np.ndarray, resolution: float, radius: float, static_free: np.ndarray | None = None
                ) -> np.ndarray:
    """Cells where the base center may be: farther than `radius` from every occupied cell (and statically free)."""
    free = ndimage.distance_transform_edt(~occupied) * resolution > radius
    return free if static_free is None else free & static_free


def astar(free: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> list[tuple[int, int]]:
    """Shortest 8-connected cell path from start to goal over free cells; raises NoPath."""
    h, w = free.shape
    if not free[goal]:
        raise NoPath(f"goal cell {goal} is not free")
    g = {start: 0.0}
    parent: dict[tuple[int, int], tuple[int, int]] = {}
    frontier = [(0.0, start)]
    done = set()
    while frontier:
        _, cell = heapq.heappop(frontier)
        if cell == goal:
            path = [cell]
            while cell in parent:
                cell = parent[cell]
                path.append(cell)
            return path[::-1]
        if cell in done:
            continue
        done.add(cell)
        r, c = cell
        for dr, dc, cost in NEIGHBOURS:
            nr, nc = r + dr, c + dc
            if not (0 <= nr < h and 0 <= nc < w) or not free[nr, nc]:
                continue
            ng = g[cell] + cost
            if ng < g.get((nr, nc), math.inf):
                g[(nr, nc)] = ng
                parent[(nr, nc)] = cell
                heapq.heappush(frontier, (ng + math.hypot(goal[0] - nr, goal[1] - nc), (nr, nc)))
    raise NoPath(f"no path from cell {start} to {goal}")


def route_lengths(free: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """Length in cells of the shortest 8-connected path from `start` to every free cell (inf: unreachable)."""
    h, w = free.shape
    dist = np.full(free.shape, math.inf)
    if not free[start]:
        return dist
    dist[start] = 0.0
    frontier = [(0.0, start)]
    while frontier:
        d, (r, c) = heapq.heappop(frontier)
        if d > dist[r, c]:
            continue
        for dr, dc, cost in NEIGHBOURS:
            nr, nc = r + dr, c + dc
            if 0 <= nr < h and 0 <= nc < w and free[nr, nc] and d + cost < dist[nr, nc]:
                dist[nr, nc] = d + cost
                heapq.heappush(frontier, (d + cost, (nr, nc)))
    return dist


def line_free(free: np.ndarray, a: tuple[int, int], b: tuple[int, int]) -> bool:
    """Whether the straight segment between two cells crosses only free cells."""
    n = int(max(abs(b[0] - a[0]), abs(b[1] - a[1]))) * 2 + 1
    rows = np.rint(np.linspace(a[0], b[0], n)).astype(int)
    cols = np.rint(np.linspace(a[1], b[1], n)).astype(int)
    return bool(free[rows, cols].all())


def shortcut(free: np.ndarray, cells: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """Drop every waypoint that a straight free segment can skip."""
    out = [cells[0]]
    i = 0
    while i < len(cells) - 1:
        j = len(cells) - 1
        while j > i + 1 and not line_free(free, cells[i], cells[j]):
            j -= 1
        out.append(cells[j])
        i = j
    return out


def plan_path(spec: GridSpec, free: np.ndarray, start: tuple[float, float, float],
              goal: tuple[float, float, float]) -> list[tuple[float, float, float]]:
    """Waypoints (x, y, yaw) from a start pose to a goal pose; the start cell is freed if the robot stands
    in the inflation of an obstacle (it got there)."""
    rs, cs, ok_s = spec.cells_of(np.array([start[:2]]))
    rg, cg, ok_g = spec.cells_of(np.array([goal[:2]]))
    if not (ok_s[0] and ok_g[0]):
        raise NoPath("start or goal outside the map")
    grid = free.copy()
    s, g = (int(rs[0]), int(cs[0])), (int(rg[0]), int(cg[0]))
    rr, cc = np.ogrid[: grid.shape[0], : grid.shape[1]]
    grid[(rr - s[0]) ** 2 + (cc - s[1]) ** 2 <= (START_FREE / spec.resolution) ** 2] = True
    cells = shortcut(grid, astar(grid, s, g))
    points = [spec.center_of(r, c) for r, c in cells[1:-1]]
    out = []
    prev = start[:2]
    for x, y in points:
        out.append((x, y, math.atan2(y - prev[1], x - prev[0])))
        prev = (x, y)
    out.append(goal)
    return out
