"""How the hand holds a door's handle: finger openings, the grasps tried and the tool's pose along the arc."""

from __future__ import annotations

import math

import numpy as np

from world.robot import rot_z, trans
from world.scene import DoorHinge, door_pose

OPEN_OPENING = 0.03  # m per finger while approaching and leaving the handle
GRASP_OPENING = 0.02  # m per finger closed around the 0.02 m handle bar
# (yaw off the door's normal, tip) of the tool axis, tried in turn: level first; for handles at least
# TIPPED_GRASP_HEIGHT high, tipped 25° up from below after, which keeps the wrist off its singularity as a
# held door swings wide (a level hold locks a 0.7 m fridge leaf at 0.75-0.9 rad). Tipped 40°, the palm's
# edge pressed on the upright bar (the arm stopped 0.012 rad short of the grasp); from below a low
# cabinet handle, the pre-grasp move ran into something the plan does not model.
LEVEL_GRASPS = tuple((math.radians(t), 0.0) for t in (0, -25, 25, -45, 45))
TIPPED_GRASPS = tuple((math.radians(t), math.radians(-25)) for t in (0, -25, 25))
TIPPED_GRASP_HEIGHT = 0.9  # m


def grasp_offset(hinge: DoorHinge, tilt: float = 0.0, pitch: float = 0.0) -> np.ndarray:
    """T_handle_tool: tool axis into the door (yawed by `tilt`, tipped down by `pitch`), fingers across the
    bar, camera upright. A tipped tool axis never lines up with the arm's horizontal wrist axis, so a
    door held that way can swing wide without the wrist passing its singularity."""
    T_handle = door_pose(hinge, 0.0)[1]
    flat = rot_z(tilt)[:3, :3] @ -T_handle[:3, 1]
    z = flat * math.cos(pitch) + np.array([0.0, 0.0, -math.sin(pitch)])
    down = np.array([0.0, 0.0, -1.0])
    x = down - np.dot(down, z) * z
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = T_handle[:3, 3]
    return np.linalg.inv(T_handle) @ T


def grasps(hinge: DoorHinge) -> list[np.ndarray]:
    """The T_handle_tool grasps tried on a door's handle, in order."""
    high = door_pose(hinge, 0.0)[1][2, 3] >= TIPPED_GRASP_HEIGHT
    return [grasp_offset(hinge, *g) for g in (*LEVEL_GRASPS, *(TIPPED_GRASPS if high else ()))]


def tool_target(hinge: DoorHinge, angle: float, T_handle_tool: np.ndarray, backoff: float = 0.0) -> np.ndarray:
    """World tool pose on the handle of a door at `angle`, backed off along the tool axis."""
    return door_pose(hinge, angle)[1] @ T_handle_tool @ trans(0.0, 0.0, -backoff)
