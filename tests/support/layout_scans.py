"""Laser scans of box layouts for localisation tests: upright boxes and one noisy 270° scan among them."""

from __future__ import annotations

import numpy as np

from services.sim_bridge.raycast import BatchRaycaster
from services.sim_bridge.sensors import simulate_scan
from world.geometry import Solid, pose_xyz_yaw
from world.sensors import LaserSpec, laser_angles

LASER_HEIGHT = 0.2
SPEC = LaserSpec()


def box(x: float, y: float, sx: float, sy: float, z: float = 0.5, sz: float = 1.0, yaw: float = 0.0) -> Solid:
    """An upright box solid."""
    return Solid("box", "box", (sx, sy, sz), pose_xyz_yaw(x, y, z, yaw))


def scan_points(solids: list[Solid], x: float, y: float, yaw: float, seed: int = 0) -> np.ndarray:
    """(N, 2) map points of one noisy 270° scan from a laser at (x, y, yaw)."""
    T = pose_xyz_yaw(x, y, LASER_HEIGHT, yaw)
    r = simulate_scan(BatchRaycaster(solids), T, SPEC, np.random.default_rng(seed))
    a = laser_angles(SPEC)
    ok = np.isfinite(r) & (r > 0.3)
    local = np.stack([r[ok] * np.cos(a[ok]), r[ok] * np.sin(a[ok])], axis=1)
    return local @ T[:2, :2].T + T[:2, 3]
