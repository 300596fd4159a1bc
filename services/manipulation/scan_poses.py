"""Camera scan configurations: the arm angles that aim the wrist camera in each scan direction."""

from __future__ import annotations

import math
from functools import cache
from typing import Literal

import numpy as np

from services.manipulation.ik import arm_ik
from services.manipulation.unreachable import Unreachable
from world.robot import ARM_HOME, ARM_TUCK, CAMERA_OPTICAL_FRAME

ScanDirection = Literal["forward", "up", "down", "left", "right", "over"]

# Camera directions of the scan configurations in the base frame: (yaw left of the heading, pitch up), rad.
SCAN_ANGLES: dict[str, tuple[float, float]] = {
    "forward": (0.0, 0.0),
    "up": (0.0, math.radians(35.0)),
    "down": (0.0, math.radians(-45.0)),
    "left": (math.radians(60.0), 0.0),
    "right": (math.radians(-60.0), 0.0),
    "over": (0.0, math.radians(-30.0)),  # from the camera raised over its tucked place (`OVER_RAISES`)
}
# m the camera is raised over its tucked place (0.87 m) to look down onto a surface at about its height,
# over the front objects (tried in order; the IK solution must stay on the tucked arm's branch)
OVER_RAISES = (0.35, 0.3, 0.25, 0.2)
SCAN_REACH_STEPS = 7  # camera places tried from tucked to home for a scan configuration


@cache
def _scan_configuration(direction: str) -> tuple[float, ...]:
    """Scan configuration, solved once per direction: the camera as close to its tucked place as the arm
    allows (a scan at a viewpoint then reaches no further than driving does, not into an open door)."""
    if direction == "forward":
        return tuple(ARM_TUCK)
    ik = arm_ik()
    tucked = ik.forward(ARM_TUCK, (0.0, 0.0, 0.0), CAMERA_OPTICAL_FRAME)[:3, 3]
    home = ik.forward(ARM_HOME, (0.0, 0.0, 0.0), CAMERA_OPTICAL_FRAME)[:3, 3]
    d = scan_direction(direction)  # type: ignore[arg-type]
    if direction == "over":
        places = [tucked + np.array([0.0, 0.0, dz]) for dz in OVER_RAISES]
    else:
        places = [tucked + share * (home - tucked) for share in np.linspace(0.0, 1.0, SCAN_REACH_STEPS)]
    for place in places:
        res = ik.camera_pose_ik(place, d, (0.0, 0.0, 0.0), seeds=[ARM_TUCK, ARM_HOME])
        if res.success and float(np.max(np.abs(res.q - np.array(ARM_TUCK)))) < math.pi:
            return tuple(float(v) for v in res.q)
    raise Unreachable(f"scan configuration {direction!r}: camera IK off by {res.position_error:.3f} m, "
                      f"{res.orientation_error:.3f} rad")


def scan_configuration(direction: ScanDirection) -> np.ndarray:
    """Arm angles aiming the wrist camera forward, ~35° up, ~45° down, ~60° left or right of the heading, or
    30° down from a place raised over the tucked one ("over")."""
    if direction not in SCAN_ANGLES:
        raise ValueError(f"unknown scan direction {direction!r}; known: {', '.join(SCAN_ANGLES)}")
    return np.array(_scan_configuration(direction))


def scan_direction(direction: ScanDirection) -> np.ndarray:
    """Unit camera axis of a scan configuration in the base frame."""
    yaw, pitch = SCAN_ANGLES[direction]
    return np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)])
