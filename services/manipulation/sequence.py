"""Arm primitives as sequences of driver commands, the same for the bus and for the in-process stack."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from services.manipulation.primitives import DoorPlan, Trajectory, Unreachable, door_open_plan, scan_configuration
from services.sim_bridge.robot import ARM_HOME, ARM_JOINTS
from services.sim_bridge.scene import Scene, door_hinge

SCAN_SECONDS = 1.5  # time of a move to a scan configuration
DOOR_OPEN_ANGLE = 1.1  # rad a door is opened to before looking inside


@dataclass(frozen=True)
class Step:
    """How one driver command ended."""

    success: bool
    message: str
    end_time: float


class ArmDriver(Protocol):
    """The robot driver's arm, gripper and door-grasp controllers."""

    def trajectory(self, traj: Trajectory) -> Step: ...
    def gripper(self, opening: float) -> Step: ...
    def grasp(self, container: str) -> Step: ...
    def release(self) -> Step: ...


@dataclass(frozen=True)
class PrimitiveResult:
    """How an arm primitive ended."""

    success: bool
    message: str
    end_time: float


def move_to(driver: ArmDriver, q: np.ndarray, seconds: float = SCAN_SECONDS) -> Step:
    """Move the arm to a configuration in one timed segment."""
    return driver.trajectory(Trajectory(list(ARM_JOINTS), np.array([seconds]), np.asarray(q, dtype=float)[None, :]))


def run_scan(driver: ArmDriver, direction: str) -> PrimitiveResult:
    """Point the camera (scan_forward/up/down/left/right) or go home."""
    q = np.array(ARM_HOME) if direction == "home" else scan_configuration(direction)
    s = move_to(driver, q)
    return PrimitiveResult(s.success, s.message, s.end_time)


def run_door(driver: ArmDriver, plan: DoorPlan) -> PrimitiveResult:
    """Open or close a door: pre-grasp, grasp, follow the hinge arc, release, retreat. Stops at the first failure
    (letting go of the handle first), so a door that cannot be moved is reported, not faked."""
    steps: list[tuple[str, callable]] = [
        ("open fingers", lambda: driver.gripper(plan.open_opening)),
        ("pre-grasp", lambda: driver.trajectory(plan.pre_grasp)),
        ("reach the handle", lambda: driver.trajectory(plan.grasp)),
        ("close fingers", lambda: driver.gripper(plan.grasp_opening)),
        ("grasp the handle", lambda: driver.grasp(plan.container)),
        ("move along the arc", lambda: driver.trajectory(plan.arc)),
        ("release the handle", driver.release),
        ("open fingers", lambda: driver.gripper(plan.open_opening)),
        ("retreat", lambda: driver.trajectory(plan.retreat)),
    ]
    end = 0.0
    holding = False
    for name, act in steps:
        s = act()
        end = max(end, s.end_time)
        holding = (holding or name == "grasp the handle" and s.success) and name != "release the handle"
        if not s.success:
            if holding:
                driver.release()
            return PrimitiveResult(False, f"{plan.container}: {name} failed: {s.message}", end)
    return PrimitiveResult(True, f"{plan.container} door moved to {plan.target_angle:.2f} rad", end)


def door_primitive(driver: ArmDriver, scene: Scene, container: str, close: bool, base_pose: tuple[float, float, float],
                   q_arm: np.ndarray, doors: dict[str, float], now: float) -> PrimitiveResult:
    """Plan and run "open" or "close" for a container from the base pose the robot believes it has;
    `doors` remembers the angle each door was left at."""
    try:
        hinge = door_hinge(scene.container(container))
        plan = door_open_plan(hinge, base_pose, q_arm, DOOR_OPEN_ANGLE, close=close,
                              current_angle=doors.get(container), scene=scene)
    except (Unreachable, KeyError, ValueError) as exc:
        return PrimitiveResult(False, str(exc), now)
    result = run_door(driver, plan)
    if result.success:
        doors[container] = 0.0 if close else plan.target_angle
    return result
