"""Arm primitives as sequences of driver commands, the same for the bus and for the in-process stack."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from services.manipulation.door_plans import DoorPlan, door_open_plan
from services.manipulation.retreat import retreat_from
from services.manipulation.scan_poses import scan_configuration
from services.manipulation.trajectory import Trajectory, joint_path, timed
from services.manipulation.unreachable import Unreachable
from world.robot import ARM_HOME, ARM_JOINTS, ARM_TUCK
from world.scene import Scene, door_hinge

SCAN_SECONDS = 1.5  # time of a move to a scan configuration
TRAJECTORY_TOLERANCE = 0.05  # rad: a trajectory is done when every joint is this close to its last point
DOOR_TOLERANCE = 0.08  # rad a moved door may end off the asked angle (the grasp's weld fixes the hand where it
# closed, a little off the planned grasp, so the held arm settles off its setpoints)
OPEN_ANGLES = (1.5, 1.2, 1.05, 0.9)  # rad a door is opened to before looking inside, widest first: a leaf left at
# 0.9 rad stands across the opening of a wide door (the grasped door locks at the wrist singularity sooner
# or later depending on the base pose; see docs)
FALLBACK_ANGLES = (0.75, 0.6)  # tried in turn when the base stands where even 0.9 rad is out of reach
DOOR_ANGLES = (*OPEN_ANGLES, *FALLBACK_ANGLES)
MIN_FURTHER = 0.1  # rad a door already open must open further for a plan to be taken


@dataclass(frozen=True)
class Step:
    """How one driver command ended (`door_angle`: the door's angle when a grasp or release ended)."""

    success: bool
    message: str
    end_time: float
    door_angle: float | None = None


@dataclass(frozen=True)
class DoorState:
    """What the robot remembers of a door it moved: the angle it left it at and how it held the handle."""

    angle: float
    T_handle_tool: np.ndarray


class ArmDriver(Protocol):
    """The robot driver's arm, gripper and door-grasp controllers."""

    def trajectory(self, traj: Trajectory) -> Step: ...
    def gripper(self, opening: float) -> Step: ...
    def grasp(self, container: str) -> Step: ...
    def release(self) -> Step: ...
    def arm_positions(self) -> np.ndarray | None: ...


@dataclass(frozen=True)
class PrimitiveResult:
    """How an arm primitive ended (`door_angle`: where a moved door was left)."""

    success: bool
    message: str
    end_time: float
    door_angle: float | None = None


def move_to(driver: ArmDriver, q: np.ndarray, seconds: float = SCAN_SECONDS) -> Step:
    """Move the arm to a configuration in one timed segment."""
    return driver.trajectory(Trajectory(list(ARM_JOINTS), np.array([seconds]), np.asarray(q, dtype=float)[None, :]))


REST_POSTURES = {"home": ARM_HOME, "tuck": ARM_TUCK}  # named arm postures besides the scans


def run_scan(driver: ArmDriver, direction: str) -> PrimitiveResult:
    """Point the camera (scan_forward/up/down/left/right), go home or tuck the arm for driving."""
    q = np.array(REST_POSTURES[direction]) if direction in REST_POSTURES else scan_configuration(direction)
    s = move_to(driver, q)
    return PrimitiveResult(s.success, s.message, s.end_time)


RetreatPlanner = Callable[[np.ndarray, float], Trajectory]  # (measured arm angles, door angle) -> retreat
SOFT_STAGES = frozenset({"reach the handle", "close fingers"})  # stopped by the handle: let the grasp decide


def back_out(plan: DoorPlan) -> Trajectory:
    """The way the arm came to the handle, backwards, then home and tucked (after a failed reach or grasp)."""
    path = [*plan.pre_grasp.positions, *plan.grasp.positions]
    return timed([*path[::-1][1:], np.array(ARM_HOME), *joint_path(np.array(ARM_HOME), np.array(ARM_TUCK))],
                 path[-1])


def run_door(driver: ArmDriver, plan: DoorPlan, replan_retreat: RetreatPlanner | None = None) -> PrimitiveResult:
    """Open or close a door: pre-grasp, grasp, follow the hinge arc, release, retreat.

    The hand closes where the reach ended even if the handle stopped it short of its goal (odometry a few
    cm off): the grasp itself then decides, within the bridge's grasp radius. A failed grasp backs the arm
    out the way it came and stops; after a grasp the hand always lets go and retreats (replanned from the
    measured arm and door if `replan_retreat` is given and can). The door's angle at the release judges
    the arc (the held arm may settle a little off its setpoints), so a door that cannot be moved is
    reported with where it was left, never faked."""
    approach = [
        ("open fingers", lambda: driver.gripper(plan.open_opening)),
        ("pre-grasp", lambda: driver.trajectory(plan.pre_grasp)),
        ("reach the handle", lambda: driver.trajectory(plan.grasp)),
        ("close fingers", lambda: driver.gripper(plan.grasp_opening)),
        ("grasp the handle", lambda: driver.grasp(plan.container)),
    ]
    leave = [
        ("release the handle", driver.release),
        ("open fingers", lambda: driver.gripper(plan.open_opening)),
        ("retreat", lambda: driver.trajectory(_retreat(driver, plan, replan_retreat, angle))),
    ]
    end, angle = 0.0, None

    def record(s: Step) -> Step:
        nonlocal end, angle
        end = max(end, s.end_time)
        angle = s.door_angle if s.door_angle is not None else angle
        return s

    short = ""
    for name, act in approach:
        s = record(act())
        if not s.success and name in SOFT_STAGES:
            short = short or f"{name}: {s.message}"
            continue
        if not s.success:
            driver.gripper(plan.open_opening)
            record(driver.trajectory(back_out(plan)))
            why = f" (after {short})" if short else ""
            return PrimitiveResult(False, f"{plan.container}: {name} failed: {s.message}{why}", end, angle)
    arc = record(driver.trajectory(plan.arc))
    failure = None
    for name, act in leave:
        s = record(act())
        if not s.success and failure is None:
            failure = f"{plan.container}: {name} failed: {s.message}"
    goal = float(plan.arc_angles[-1])
    arc_note = "" if arc.success else f" (the arc: {arc.message})"
    if failure is None and angle is not None and abs(angle - goal) > DOOR_TOLERANCE:
        failure = f"{plan.container}: the door was left at {angle:.2f} rad, not {goal:.2f} rad{arc_note}"
    if failure is None and angle is None and not arc.success:
        failure = f"{plan.container}: move along the arc failed: {arc.message}"
    if failure is not None:
        return PrimitiveResult(False, failure, end, angle)
    return PrimitiveResult(True, f"{plan.container} door moved to {goal if angle is None else angle:.2f} rad{arc_note}",
                           end, angle)


def _retreat(driver: ArmDriver, plan: DoorPlan, replan: RetreatPlanner | None, angle: float | None) -> Trajectory:
    """The retreat from where the arm and the door are, or the planned one if they are unknown or it fails."""
    q = driver.arm_positions() if replan is not None and angle is not None else None
    if q is None:
        return plan.retreat
    try:
        return replan(q, angle)
    except Unreachable:
        return plan.retreat


def door_primitive(driver: ArmDriver, scene: Scene, container: str, close: bool, base_pose: tuple[float, float, float],
                   q_arm: np.ndarray, doors: dict[str, DoorState], now: float, max_angle: float = 0.0
                   ) -> PrimitiveResult:
    """Plan and run "open" (no wider than `max_angle` if it is positive) or "close" for a container from the
    base pose the robot believes it has; `doors` remembers each moved door (closing uses the grasp and the
    angle that opening left)."""
    state = doors.get(container)
    if close and state is None:
        return PrimitiveResult(False, f"{container}: not opened by this robot, nothing to close", now)
    try:
        plan = _door_plan(scene, container, close, base_pose, q_arm, state, max_angle)
    except (Unreachable, KeyError, ValueError) as exc:
        return PrimitiveResult(False, str(exc), now)
    hinge = door_hinge(scene.container(container))
    result = run_door(driver, plan, lambda q, angle: retreat_from(hinge, base_pose, q, angle, scene))
    left = result.door_angle if result.door_angle is not None else (
        (0.0 if close else plan.target_angle) if result.success else None)
    if left is not None and left > 0.02:
        doors[container] = DoorState(left, plan.T_handle_tool)
    elif left is not None:
        doors.pop(container, None)
    return result


def _door_plan(scene: Scene, container: str, close: bool, base_pose: tuple[float, float, float], q_arm: np.ndarray,
               state: DoorState | None, max_angle: float = 0.0) -> DoorPlan:
    """The widest opening (up to `max_angle` if positive) or the closing plannable from this base pose; raises
    Unreachable."""
    hinge = door_hinge(scene.container(container))
    if close:
        return door_open_plan(hinge, base_pose, q_arm, state.angle, close=True, current_angle=state.angle,
                              scene=scene, grasp=state.T_handle_tool)
    start = state.angle if state is not None else None
    failure: Unreachable | None = None
    tried: list[str] = []
    targets = [a for a in DOOR_ANGLES if (start is None or a > start) and (max_angle <= 0.0 or a <= max_angle + 1e-9)]
    if not targets:
        where = "closed" if start is None else f"already open to {start:.2f} rad"
        limit = f", and no opening angle is at most the {max_angle:.2f} rad asked" if max_angle > 0.0 else ""
        raise Unreachable(f"{container}: {where}{limit}")
    for target in targets:
        try:
            # any grasp: a door opened further may be held from another base pose than the one that opened it;
            # opening it further, the widest arc that gets MIN_FURTHER on but stops short ends where it gets
            return door_open_plan(hinge, base_pose, q_arm, target, current_angle=start, scene=scene,
                                  at_least=None if start is None else start + MIN_FURTHER)
        except Unreachable as exc:
            failure = failure or exc
            tried.append(f"{target:.2f} rad: reached {exc.reached:.2f}")
    raise Unreachable(f"{failure} (tried {', '.join(tried)})", failure.reached)
