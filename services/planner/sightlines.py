"""Plan-view sight lines into an open container: which share of its interior a camera place sees past the
door leaf and the side panels, and whether the base stands clear of the open leaf."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from world.scene import Container, Receptacle, box_corners_xy, door_hinge, door_pose

SAMPLES = 4  # interior sample points per side of a receptacle's footprint
INSET = 0.15  # share of the footprint kept clear of the samples at each edge

Segment = tuple[np.ndarray, np.ndarray]


def interior_samples(rec: Receptacle) -> np.ndarray:
    """(SAMPLES², 2) plan-view points spread over a receptacle's footprint."""
    u = np.linspace(-0.5 + INSET, 0.5 - INSET, SAMPLES)
    local = np.array([(a * rec.size[0], b * rec.size[1]) for a in u for b in u])
    c, s = math.cos(rec.yaw), math.sin(rec.yaw)
    return local @ np.array([[c, s], [-s, c]]) + rec.center[:2]


def leaf_corners(container: Container, angle: float) -> np.ndarray:
    """Plan-view corners (4 x 2) of a container's door leaf opened by `angle` rad."""
    hinge = door_hinge(container)
    T_leaf = door_pose(hinge, angle)[0]
    return box_corners_xy(T_leaf[:3, 3], hinge.leaf_size, math.atan2(T_leaf[1, 0], T_leaf[0, 0]))


def _edges(corners: np.ndarray, skip: Sequence[int] = ()) -> list[Segment]:
    """The edges of a closed polygon, edge i from corner i to i + 1, without those in `skip`."""
    n = len(corners)
    return [(corners[i], corners[(i + 1) % n]) for i in range(n) if i not in skip]


def leaf_edges(container: Container, angle: float) -> list[Segment]:
    """The edges of a container's door leaf opened by `angle` rad (sight lines do not cross it)."""
    return _edges(leaf_corners(container, angle))


def blockers(container: Container, angle: float) -> list[Segment]:
    """Segments a sight line into the container must not cross: the open leaf and the body's back and sides."""
    body = box_corners_xy(container.center, container.size, container.yaw)
    return [*leaf_edges(container, angle), *_edges(body, skip=(3,))]  # edge 3 (+x side) is the front


def _crosses(p: np.ndarray, q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per row of p (N,2), whether segment p→q crosses segment a→b (proper crossings)."""
    def orient(u: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
        return (v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1]) - (v[..., 1] - u[..., 1]) * (w[..., 0] - u[..., 0])

    d1, d2 = orient(a, b, p), orient(a, b, q)
    d3, d4 = orient(p, q, a), orient(p, q, b)
    return (d1 * d2 < 0) & (d3 * d4 < 0)


def visible_share(camera_xy: np.ndarray, targets: np.ndarray, walls: Sequence[Segment]) -> float:
    """Share of the target points whose sight line from the camera crosses none of the walls."""
    cam = np.broadcast_to(np.asarray(camera_xy, dtype=float), targets.shape)
    blocked = np.zeros(len(targets), dtype=bool)
    for a, b in walls:
        blocked |= _crosses(cam, targets, a, b)
    return float(np.mean(~blocked))


def clear_of(corners: np.ndarray, xy: tuple[float, float], radius: float) -> bool:
    """Whether a disc stays farther than `radius` from a convex polygon (and outside it)."""
    p = np.asarray(xy, dtype=float)
    edges = _edges(corners)
    dist = min(_point_segment_distance(p, a, b) for a, b in edges)
    inside = all(_cross(b - a, p - a) >= 0 for a, b in edges)
    return not inside and dist > radius


def _cross(u: np.ndarray, v: np.ndarray) -> float:
    """z of the cross product of two plane vectors."""
    return float(u[0] * v[1] - u[1] * v[0])


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance from a point to a segment."""
    ab = b - a
    t = float(np.clip(np.dot(p - a, ab) / max(float(np.dot(ab, ab)), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))
