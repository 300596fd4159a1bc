"""Planar geometry of yawed boxes: distances, overlaps, door swings and the free floor around them."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable

import numpy as np

from world.robot import ROBOT_RADIUS
from world.scene import Container, Room, Scene, box_corners_xy, door_hinge, door_pose

REACH = 0.8  # how near reachable free floor must come to a receptacle's front
GRID = 0.05  # cell size of the free-floor grid


def point_box_distance(p: tuple[float, float], center: Iterable[float], size: Iterable[float],
                       yaw: float) -> float:
    """Planar distance from a point to a yawed box's footprint (0 inside)."""
    cx, cy, _ = center
    sx, sy, _ = size
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = p[0] - cx, p[1] - cy
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    return math.hypot(max(abs(lx) - sx / 2, 0.0), max(abs(ly) - sy / 2, 0.0))


def _yaw_of(T: np.ndarray) -> float:
    """Yaw of a 4x4 transform about +z."""
    return math.atan2(T[1, 0], T[0, 0])


def boxes_overlap(a: tuple[Iterable[float], Iterable[float], float],
                  b: tuple[Iterable[float], Iterable[float], float], tol: float = 1e-3) -> bool:
    """Whether two yawed boxes (center, size, yaw) interpenetrate by more than `tol`."""
    (ca, sa, ya), (cb, sb, yb) = a, b
    ca, sa, cb, sb = tuple(ca), tuple(sa), tuple(cb), tuple(sb)
    if ca[2] + sa[2] / 2 - tol <= cb[2] - sb[2] / 2 or cb[2] + sb[2] / 2 - tol <= ca[2] - sa[2] / 2:
        return False
    pa, pb = box_corners_xy(ca, sa, ya), box_corners_xy(cb, sb, yb)
    for yaw in (ya, ya + math.pi / 2, yb, yb + math.pi / 2):
        axis = np.array([math.cos(yaw), math.sin(yaw)])
        qa, qb = pa @ axis, pb @ axis
        if qa.max() - tol <= qb.min() or qb.max() - tol <= qa.min():
            return False
    return True


def door_boxes(c: Container, angle: float) -> list[tuple[tuple, tuple, float]]:
    """(center, size, yaw) of a container's door leaf and handle at `angle`."""
    h = door_hinge(c)
    T_leaf, T_handle = door_pose(h, angle)
    return [(tuple(T_leaf[:3, 3]), h.leaf_size, _yaw_of(T_leaf)),
            (tuple(T_handle[:3, 3]), h.handle_size, _yaw_of(T_handle))]


def door_clear(room: Room, c: Container, others: list[tuple[tuple, tuple, float]], angle: float) -> bool:
    """Whether a container's door at `angle` stays inside the room and clear of the `others` boxes."""
    for box in door_boxes(c, angle):
        pts = box_corners_xy(*box)
        if (pts[:, 0].min() < -1e-3 or pts[:, 1].min() < -1e-3 or pts[:, 0].max() > room.size_x + 1e-3
                or pts[:, 1].max() > room.size_y + 1e-3):
            return False
        if any(boxes_overlap(box, o) for o in others):
            return False
    return True


def reachable_fronts(scene: Scene, radius: float = ROBOT_RADIUS, reach: float = REACH,
                     cell: float = GRID) -> dict[str, bool]:
    """For each receptacle, whether free floor reachable from the dock lies within `reach` of its front."""
    free, origin = free_grid(scene, radius, cell)
    seen = _flood(free, _cell_of(scene.dock.x, scene.dock.y, origin, cell))
    ii, jj = np.nonzero(seen)
    xs, ys = origin[0] + (ii + 0.5) * cell, origin[1] + (jj + 0.5) * cell
    out = {}
    for r in scene.receptacles:
        fx, fy = r.front_xy()
        out[r.name] = bool(np.any(np.hypot(xs - fx, ys - fy) <= reach))
    return out


def free_grid(scene: Scene, radius: float, cell: float) -> tuple[np.ndarray, tuple[float, float]]:
    """Occupancy grid (True = a robot of `radius` centered there is clear) over the room."""
    nx, ny = int(math.ceil(scene.room.size_x / cell)), int(math.ceil(scene.room.size_y / cell))
    xs = (np.arange(nx) + 0.5) * cell
    ys = (np.arange(ny) + 0.5) * cell
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    sx, sy = scene.room.size_x, scene.room.size_y
    free = (gx >= radius) & (gx <= sx - radius) & (gy >= radius) & (gy <= sy - radius)
    for p in [*scene.furniture, *scene.containers]:
        c, s = math.cos(p.yaw), math.sin(p.yaw)
        dx, dy = gx - p.center[0], gy - p.center[1]
        lx, ly = np.abs(c * dx + s * dy) - p.size[0] / 2, np.abs(-s * dx + c * dy) - p.size[1] / 2
        dist = np.hypot(np.maximum(lx, 0), np.maximum(ly, 0))
        free &= dist > radius
    return free, (0.0, 0.0)


def _cell_of(x: float, y: float, origin: tuple[float, float], cell: float) -> tuple[int, int]:
    """Grid index of the cell holding (x, y)."""
    return int((x - origin[0]) // cell), int((y - origin[1]) // cell)


def _flood(free: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """Cells 4-connected to `start` through free cells."""
    seen = np.zeros_like(free)
    i0, j0 = start
    if not (0 <= i0 < free.shape[0] and 0 <= j0 < free.shape[1]) or not free[i0, j0]:
        return seen
    seen[i0, j0] = True
    queue = deque([start])
    while queue:
        i, j = queue.popleft()
        for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            if 0 <= a < free.shape[0] and 0 <= b < free.shape[1] and free[a, b] and not seen[a, b]:
                seen[a, b] = True
                queue.append((a, b))
    return seen
