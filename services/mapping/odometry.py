"""Planar LiDAR odometry: both 2D lasers merged in base_link and registered with kiss-icp.

Frames: `map` is the home's fixed frame; `odom` is the map pose of the base when the odometry
started (each task starts at the dock, a known map pose); the odometry publishes T_odom_base, and
T_map_odom moves only when a fix against the home's layout corrects the drift (`localise.py`).
The pose is kept in SE(2): x, y, yaw, with z = 0.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np
from kiss_icp.config import load_config
from kiss_icp.kiss_icp import KissICP
from pydantic import BaseModel, ConfigDict, Field


class ScanAngles(Protocol):
    """Anything with LaserScan-style angles (a LaserSpec or a LaserScan message)."""

    angle_min: float
    angle_increment: float


Angles = np.ndarray | ScanAngles
ScanInput = tuple[np.ndarray, Angles]


class OdometrySettings(BaseModel):
    """kiss-icp parameters for a dense 2D scan of a room."""

    model_config = ConfigDict(extra="forbid")
    voxel_size: float = Field(0.05, gt=0, description="kiss-icp voxel size (m)")
    max_range: float = Field(10.0, gt=0, description="ranges beyond this are dropped (m, laser frame)")
    min_range: float = Field(0.3, ge=0, description="ranges below this are dropped (m, laser frame)")
    max_points_per_voxel: int = Field(20, ge=1)
    initial_threshold: float = Field(2.0, gt=0, description="kiss-icp adaptive threshold start (m)")
    min_motion_th: float = Field(0.1, ge=0, description="kiss-icp motion needed to adapt the threshold (m)")
    max_iterations: int = Field(500, ge=1)
    convergence: float = Field(1e-4, gt=0)
    max_threads: int = Field(1, ge=0, description="kiss-icp registration threads (0: automatic); with more than "
                             "one its sums come in a varying order and the poses, so the maps and episodes, differ "
                             "from run to run")
    still_median: float = Field(0.008, ge=0, description="once the base has come to rest, a scan whose ranges "
                                "differ from the last registered scan's by at most this in the median (m) is taken "
                                "from the same pose and not registered (the arm works); 0: register every scan")
    rest_speed: float = Field(0.02, ge=0, description="the base is at rest when its last registered speed is "
                              "below this (m/s) and its turn rate below this (rad/s)")


@dataclass(frozen=True)
class OdometryEstimate:
    """One odometry output: poses at time t and the body velocity (vx m/s, wz rad/s)."""

    t: float
    T_map_base: np.ndarray
    T_odom_base: np.ndarray
    T_map_odom: np.ndarray
    velocity: tuple[float, float]
    num_points: int
    registered: bool = True  # False: the scans matched the last registered ones, the pose was kept

    @property
    def pose2d(self) -> tuple[float, float, float]:
        """(x, y, yaw) of the base in the map."""
        return se2_of(self.T_map_base)


def se2_of(T: np.ndarray) -> tuple[float, float, float]:
    """(x, y, yaw) of a 4x4 transform, dropping z, roll and pitch."""
    return float(T[0, 3]), float(T[1, 3]), math.atan2(T[1, 0], T[0, 0])


def se2_matrix(x: float, y: float, yaw: float) -> np.ndarray:
    """4x4 transform of a planar pose."""
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:2, 3] = (x, y)
    return T


def project_se2(T: np.ndarray) -> np.ndarray:
    """The nearest planar transform (same x, y, yaw; z, roll, pitch zeroed)."""
    return se2_matrix(*se2_of(np.asarray(T, dtype=float)))


def beam_angles(angles: Angles, n: int) -> np.ndarray:
    """Angles of n beams, from an array or from angle_min / angle_increment."""
    if not hasattr(angles, "angle_min"):
        a = np.asarray(angles, dtype=np.float64).reshape(-1)
        if a.size != n:
            raise ValueError(f"{a.size} angles for {n} ranges")
        return a
    return float(angles.angle_min) + np.arange(n) * float(angles.angle_increment)


def scan_points_in_base(
    ranges: np.ndarray, angles: Angles, T_base_laser: np.ndarray, min_range: float, max_range: float
) -> np.ndarray:
    """(M,3) points of the valid ranges in base_link, flattened to z = 0."""
    r = np.asarray(ranges, dtype=np.float64).reshape(-1)
    a = beam_angles(angles, r.size)
    ok = np.isfinite(r) & (r >= min_range) & (r <= max_range)
    r, a = r[ok], a[ok]
    local = np.stack([r * np.cos(a), r * np.sin(a), np.zeros_like(r)], axis=1)
    T = np.asarray(T_base_laser, dtype=np.float64)
    pts = local @ T[:3, :3].T + T[:3, 3]
    pts[:, 2] = 0.0
    return pts


def kiss_config(settings: OdometrySettings, mount_reach: float) -> Any:
    """kiss-icp config; range limits widened by the mounts' reach since points are in base_link."""
    cfg = load_config(None)
    cfg.data.deskew = False
    cfg.data.min_range = 0.0
    cfg.data.max_range = settings.max_range + mount_reach
    cfg.mapping.voxel_size = settings.voxel_size
    cfg.mapping.max_points_per_voxel = settings.max_points_per_voxel
    cfg.adaptive_threshold.initial_threshold = settings.initial_threshold
    cfg.adaptive_threshold.min_motion_th = settings.min_motion_th
    cfg.registration.max_num_iterations = settings.max_iterations
    cfg.registration.convergence_criterion = settings.convergence
    cfg.registration.max_num_threads = settings.max_threads
    return cfg


def body_velocity(T_prev: np.ndarray, T_cur: np.ndarray, dt: float) -> tuple[float, float]:
    """Forward speed and yaw rate between two planar poses dt apart."""
    if dt <= 0:
        return 0.0, 0.0
    dx, _, dyaw = se2_of(np.linalg.inv(T_prev) @ T_cur)
    return dx / dt, dyaw / dt


class LaserOdometry:
    """kiss-icp on the merged planar cloud of several lasers fixed to base_link."""

    def __init__(
        self,
        settings: OdometrySettings,
        T_base_lasers: Mapping[str, np.ndarray],
        initial_pose_map_base: np.ndarray,
    ) -> None:
        if not T_base_lasers:
            raise ValueError("no laser mounts given")
        self.settings = settings
        self.T_base_lasers = {k: np.asarray(T, dtype=np.float64) for k, T in T_base_lasers.items()}
        self.mount_reach = max(float(np.linalg.norm(T[:2, 3])) for T in self.T_base_lasers.values())
        self.reset(initial_pose_map_base)

    def reset(self, initial_pose_map_base: np.ndarray) -> None:
        """Start afresh: odom = the map pose given (the base's pose now), no scans registered."""
        self.T_map_odom = project_se2(initial_pose_map_base)
        self.icp = KissICP(kiss_config(self.settings, self.mount_reach))
        self.frames = 0
        self.last: OdometryEstimate | None = None
        self.last_cloud = np.zeros((0, 3))
        self.key_ranges = np.zeros(0)  # the ranges of the last registered scans, lasers in name order
        self.key_velocity = (np.inf, np.inf)  # the velocity the last registered scans gave

    def cloud(self, scans: Mapping[str, ScanInput]) -> np.ndarray:
        """(N,3) merged points of the scans in base_link (z = 0), lasers in name order."""
        unknown = set(scans) - set(self.T_base_lasers)
        if unknown:
            raise KeyError(f"scans from unknown lasers {sorted(unknown)}; known: {sorted(self.T_base_lasers)}")
        s = self.settings
        parts = [scan_points_in_base(*scans[k], self.T_base_lasers[k], s.min_range, s.max_range)
                 for k in sorted(scans)]  # a fixed point order: kiss-icp's voxel sampling keeps the first
        return np.vstack(parts) if parts else np.zeros((0, 3))

    def add_scans(self, t: float, scans: Mapping[str, ScanInput]) -> OdometryEstimate:
        """Register the scans taken at time t (one per laser); with no valid point, or unmoved while the base
        rests (`still_median`), the pose is kept."""
        pts = self.cloud(scans)
        ranges = np.concatenate([np.asarray(scans[k][0], dtype=np.float64).ravel() for k in sorted(scans)])
        if self._same_pose(ranges):
            self.last = replace(self.last, t=t, velocity=(0.0, 0.0), num_points=len(pts), registered=False)
            return self.last
        self.key_ranges = ranges
        self.last_cloud = pts
        if len(pts) > 0:
            self.icp.register_frame(np.ascontiguousarray(pts), np.array([]))
            self.frames += 1
        T_odom_base = project_se2(self.icp.last_pose)
        velocity = (0.0, 0.0) if self.last is None else body_velocity(self.last.T_odom_base, T_odom_base,
                                                                      t - self.last.t)
        self.key_velocity = velocity
        self.last = OdometryEstimate(t, self.T_map_odom @ T_odom_base, T_odom_base, self.T_map_odom.copy(),
                                     velocity, len(pts))
        return self.last

    def _same_pose(self, ranges: np.ndarray) -> bool:
        """Whether scans with these ranges were taken where the last registered ones were (`still_median`)."""
        limit = self.settings.still_median
        if limit <= 0 or ranges.shape != self.key_ranges.shape or self.last is None:
            return False
        if max(abs(v) for v in self.key_velocity) >= self.settings.rest_speed:
            return False
        both = np.isfinite(ranges) & np.isfinite(self.key_ranges)
        if both.sum() < 0.5 * len(ranges):
            return False
        return float(np.median(np.abs(ranges[both] - self.key_ranges[both]))) <= limit

    def correct(self, dx: float, dy: float, dyaw: float) -> OdometryEstimate | None:
        """Move `map→odom` by a planar correction in `map`; the last estimate follows."""
        self.T_map_odom = project_se2(se2_matrix(dx, dy, dyaw) @ self.T_map_odom)
        if self.last is not None:
            self.last = replace(self.last, T_map_base=self.T_map_odom @ self.last.T_odom_base,
                                T_map_odom=self.T_map_odom.copy())
        return self.last
