"""Localisation against the home's known layout: the merged laser cloud registered to the static outlines.

kiss-icp gives odometry, and odometry drifts (about 3 cm after a 12 m episode, enough to put a finger on
a cabinet's handle instead of around it). The home's walls, furniture and container bodies do not move,
so their outlines in the lasers' plane are a map to localise against. A fix is a point-to-line
Gauss-Newton registration of the cloud, as the odometry places it in `map`, to those outlines; the
correction it finds moves `map→odom`. A fix is refused when too few points lie near an outline (doors
open, people, clutter) or when the outlines seen do not pin every direction (one straight wall).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.spatial import cKDTree

from services.mapping.odometry import LaserOdometry
from world.geometry import Solid

UPRIGHT = 0.999  # |z axis · world z| of a box that stands upright


class LocalisationSettings(BaseModel):
    """When and how the odometry is corrected against the layout's outlines."""

    model_config = ConfigDict(extra="forbid")
    enabled: bool = True
    period: float = Field(0.1, gt=0, description="sim seconds between fixes (kiss-icp drifts up to 1 cm/s "
                          "while doors swing through the lasers' plane)")
    max_points: int = Field(500, ge=10, description="the cloud is thinned evenly to at most this many points")
    spacing: float = Field(0.02, gt=0, description="m between the outline's sample points")
    max_distance: float = Field(0.1, gt=0, description="a point farther than this from every outline is ignored (m)")
    robust_scale: float = Field(0.01, gt=0, description="residual scale of the Cauchy weights (m): points off the "
                                "outline by much more (an open door, an object) count little")
    iterations: int = Field(10, ge=1)
    min_inliers: float = Field(0.5, ge=0, le=1, description="share of the points that must lie near an outline")
    min_points: int = Field(100, ge=3)
    min_constraint: float = Field(0.05, ge=0, description="smallest eigenvalue of the normalised information "
                                  "matrix per point (translation in m, rotation in m of lever arm): below it "
                                  "a direction is not pinned down")
    max_correction: float = Field(0.2, gt=0, description="a fix that moves the pose farther than this (m) is refused")
    max_rotation: float = Field(0.1, gt=0, description="the same for the heading (rad)")
    settled_shift: float = Field(0.001, ge=0, description="while the base rests (its scans unregistered), fixes "
                                 "go on only until one moves the pose by less than this (m, and rad)")


@dataclass(frozen=True)
class Outline:
    """Points sampled on the layout's edges in the lasers' plane, with the edges' unit normals."""

    points: np.ndarray  # (N, 2)
    normals: np.ndarray  # (N, 2)


@dataclass(frozen=True)
class Fix:
    """A registration: the correction T (3x3, planar) to apply in `map`, the inlier share and the rms residual."""

    T: np.ndarray
    inliers: float
    rms: float

    @property
    def shift(self) -> tuple[float, float, float]:
        """(dx, dy, dyaw) of the correction."""
        return float(self.T[0, 2]), float(self.T[1, 2]), math.atan2(self.T[1, 0], self.T[0, 0])

    def within(self, limit: float) -> bool:
        """Whether the correction moves the pose by at most `limit` (m of the origin's shift, and rad)."""
        dx, dy, dyaw = self.shift
        return math.hypot(dx, dy) <= limit and abs(dyaw) <= limit


def layout_outline(solids: Iterable[Solid], height: float, spacing: float) -> Outline:
    """The edges of the upright boxes that the plane z = `height` cuts, sampled every `spacing` m."""
    points, normals = [], []
    for s in solids:
        T = np.asarray(s.pose, dtype=float)
        if s.kind != "box" or abs(T[2, 2]) < UPRIGHT or abs(T[2, 3] - height) > s.size[2] / 2:
            continue
        hx, hy = s.size[0] / 2, s.size[1] / 2
        corners = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])  # counter-clockwise
        world = corners @ T[:2, :2].T + T[:2, 3]
        for a, b in zip(world, np.roll(world, -1, axis=0), strict=True):
            edge = b - a
            length = float(np.linalg.norm(edge))
            n = max(1, math.ceil(length / spacing))
            f = (np.arange(n) + 0.5) / n
            points.append(a + f[:, None] * edge)
            normals.append(np.tile([edge[1] / length, -edge[0] / length], (n, 1)))  # outward of a ccw loop
    if not points:
        raise ValueError(f"no upright box reaches the lasers' height {height:g} m")
    return Outline(np.vstack(points), np.vstack(normals))


def se2(dx: float, dy: float, dyaw: float) -> np.ndarray:
    """3x3 planar transform."""
    c, s = math.cos(dyaw), math.sin(dyaw)
    return np.array([[c, -s, dx], [s, c, dy], [0.0, 0.0, 1.0]])


class LayoutLocaliser:
    """Registers planar clouds in `map` to the layout's outline."""

    def __init__(self, outline: Outline, settings: LocalisationSettings) -> None:
        self.outline = outline
        self.settings = settings
        self.tree = cKDTree(outline.points)

    @classmethod
    def at_lasers(cls, solids: Iterable[Solid], T_base_lasers: Mapping[str, np.ndarray],
                  settings: LocalisationSettings) -> LayoutLocaliser:
        """The localiser of a layout cut at the lasers' mean height above the base."""
        height = float(np.mean([np.asarray(T)[2, 3] for T in T_base_lasers.values()]))
        return cls(layout_outline(solids, height, settings.spacing), settings)

    def fix(self, odometry: LaserOdometry) -> Fix | None:
        """Register the odometry's last cloud, where it places it in `map`, and correct `map→odom` by the fix."""
        if odometry.last is None:
            return None
        T = odometry.last.T_map_base
        fix = self.register(odometry.last_cloud[:, :2] @ T[:2, :2].T + T[:2, 3])
        if fix is not None:
            odometry.correct(*fix.shift)
        return fix

    def register(self, points: np.ndarray) -> Fix | None:
        """The correction that moves the (N, 2) cloud onto the outline, or None if it is not trusted."""
        fix = self.solve(points, self.settings.max_distance)
        if fix is None:
            return None
        s, T = self.settings, fix.T
        center = self._thinned(points).mean(axis=0)
        moved = np.linalg.norm(T[:2, :2] @ center + T[:2, 2] - center)
        if moved > s.max_correction or abs(fix.shift[2]) > s.max_rotation:
            return None
        return fix

    def solve(self, points: np.ndarray, max_distance: float, iterations: int | None = None,
              robust_scale: float | None = None) -> Fix | None:
        """Gauss-Newton from where the (N, 2) cloud lies, pairing points within `max_distance` of the outline
        (Cauchy weights of `robust_scale`); None if too few pair up or a direction is not pinned down. No limit
        on how far the fix moves it."""
        s = self.settings
        scale = robust_scale or s.robust_scale
        p0 = self._thinned(points)
        if len(p0) < s.min_points:
            return None
        center = p0.mean(axis=0)
        x = np.zeros(3)  # dx, dy, dyaw about the cloud's center
        for _ in range(iterations or s.iterations):
            p = self._moved(p0, center, x)
            dist, idx = self.tree.query(p, distance_upper_bound=max_distance)
            near = np.isfinite(dist)
            if near.sum() < max(s.min_points, s.min_inliers * len(p0)):
                return None
            n, q = self.outline.normals[idx[near]], self.outline.points[idx[near]]
            lever = p[near] - center - x[:2]
            J = np.column_stack([n, n[:, 0] * -lever[:, 1] + n[:, 1] * lever[:, 0]])
            r = np.einsum("ij,ij->i", n, p[near] - q)
            w = 1.0 / (1.0 + (r / scale) ** 2)
            H = J.T @ (J * w[:, None])
            if np.linalg.eigvalsh(H / w.sum())[0] < s.min_constraint:
                return None
            step = -np.linalg.solve(H, J.T @ (w * r))
            x += step
            if np.linalg.norm(step[:2]) < 1e-5 and abs(step[2]) < 1e-5:
                break
        T = se2(*(center + x[:2]), x[2]) @ se2(-center[0], -center[1], 0.0)
        return Fix(T, float(near.mean()), float(np.sqrt(np.mean(r**2))))

    def _thinned(self, points: np.ndarray) -> np.ndarray:
        """The cloud's (x, y), thinned evenly to at most `max_points`."""
        p0 = np.asarray(points, dtype=float)[:, :2]
        return p0[:: max(1, math.ceil(len(p0) / self.settings.max_points))]

    @staticmethod
    def _moved(p: np.ndarray, center: np.ndarray, x: np.ndarray) -> np.ndarray:
        c, s = math.cos(x[2]), math.sin(x[2])
        R = np.array([[c, -s], [s, c]])
        return (p - center) @ R.T + center + x[:2]
