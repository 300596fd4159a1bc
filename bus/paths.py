"""nav_msgs/Path construction shared by clients of the base controller."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from bus.rosmsg import header, pose_msg
from schemas import registry
from schemas.types import new
from world.geometry import pose_xyz_yaw


def path_msg(points: Iterable[tuple[float, float, float]], frame_id: str = "map") -> Any:
    """nav_msgs/Path of (x, y, yaw) poses."""
    poses = [new(registry.POSE_STAMPED, header=header(0.0, frame_id), pose=pose_msg(pose_xyz_yaw(x, y, 0.0, yaw)))
             for x, y, yaw in points]
    return new(registry.PATH, header=header(0.0, frame_id), poses=poses)
