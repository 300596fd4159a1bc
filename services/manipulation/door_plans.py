"""Door plans: reach and grasp a handle, follow its arc to an angle, release and retreat, as timed trajectories."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from services.manipulation.clearance import arm_clear, arm_obstacles
from services.manipulation.handle_grasps import GRASP_OPENING, OPEN_OPENING, grasps, tool_target
from services.manipulation.ik import BasePose, arm_ik, singular
from services.manipulation.retreat import retreat_path
from services.manipulation.trajectory import MAX_JUMP, Trajectory, check_jumps, joint_path, timed
from services.manipulation.unreachable import Unreachable
from world.robot import ARM_SEEDS
from world.scene import DoorHinge, Scene

ARC_STEP = 0.05  # rad of door angle between arc waypoints
SHORT_BACKOFF = 0.05  # rad an opening that stops short ends before the angle where the arc fails
DOOR_SPEED = 0.3  # rad/s of door angle while pulling or pushing


@dataclass(frozen=True)
class DoorPlan:
    """Opening (or closing) one door: approach, grasp, move the handle along its arc, release, retreat."""

    container: str
    base_pose: BasePose
    start_angle: float
    target_angle: float
    T_handle_tool: np.ndarray
    open_opening: float
    grasp_opening: float
    pre_grasp: Trajectory
    grasp: Trajectory
    arc: Trajectory
    arc_angles: np.ndarray
    retreat: Trajectory

    def trajectories(self) -> list[tuple[str, Trajectory]]:
        """Trajectories in execution order. Fingers to open_opening first; after `grasp` close them to
        grasp_opening and grasp the handle; after `arc` release it and open them to open_opening again."""
        return [("pre_grasp", self.pre_grasp), ("grasp", self.grasp), ("arc", self.arc), ("retreat", self.retreat)]


def _arc(hinge: DoorHinge, base_pose: BasePose, q_grasp: np.ndarray, T_handle_tool: np.ndarray,
         angles: np.ndarray, obstacles: Sequence[tuple[np.ndarray, Sequence[float]]],
         at_least: float | None = None) -> list[np.ndarray]:
    """Arm angles along the handle's arc, each seeded from the previous; Unreachable names the angle reached
    (with `at_least`, an arc that stops short past that angle ends there instead)."""
    ik, out, q = arm_ik(), [], q_grasp
    reached = float(angles[0])
    for a in angles[1:]:
        res = ik.solve(tool_target(hinge, float(a), T_handle_tool), base_pose, seeds=[q])
        problem = ""
        if not res.success:
            problem = f"the handle is out of reach (off by {res.position_error:.3f} m)"
        elif float(np.max(np.abs(res.q - q))) > MAX_JUMP:
            problem = "the arm would have to jump to another IK branch"
        elif singular(res.q) or math.sin(float(res.q[4])) * math.sin(float(q[4])) <= 0.0:
            problem = "the wrist would pass its singularity (the held door locks there)"
        elif not arm_clear(res.q, base_pose, hinge, float(a), obstacles):
            problem = "the arm would hit the door or the furniture"
        if problem and at_least is not None:  # stop SHORT_BACKOFF short of the trouble, if still past at_least
            keep = [q for q, b in zip(out, angles[1:], strict=False) if b <= a - SHORT_BACKOFF + 1e-9]
            if keep and float(angles[len(keep)]) >= at_least - 1e-9:
                return keep
        if problem:
            raise Unreachable(f"{hinge.container}: door reaches only {reached:.2f} rad of {angles[-1]:.2f} rad "
                              f"from base pose {_fmt(base_pose)}: at {a:.2f} rad {problem}", reached)
        out.append(res.q)
        q, reached = res.q, float(a)
    return out


def _fmt(base_pose: BasePose) -> str:
    """Short text of a base pose."""
    return f"({base_pose[0]:.2f}, {base_pose[1]:.2f}, {base_pose[2]:.2f})"


def _hold(hinge: DoorHinge, base_pose: BasePose, angle: float, T_handle_tool: np.ndarray,
          seed: np.ndarray, obstacles: Sequence[tuple[np.ndarray, Sequence[float]]]) -> np.ndarray:
    """Arm angles holding the handle of the door at an angle."""
    res = arm_ik().solve(tool_target(hinge, angle, T_handle_tool), base_pose, seeds=[seed])
    if not res.success:
        raise Unreachable(f"{hinge.container}: the handle at {angle:.2f} rad is out of reach from base pose "
                          f"{_fmt(base_pose)} (off by {res.position_error:.3f} m)")
    if singular(res.q):
        raise Unreachable(f"{hinge.container}: holding the handle at {angle:.2f} rad puts the arm near a singularity")
    if not arm_clear(res.q, base_pose, hinge, angle, obstacles):
        raise Unreachable(f"{hinge.container}: the arm would hit the door or furniture holding the handle "
                          f"at {angle:.2f} rad")
    return res.q


def _trace_to(hinge: DoorHinge, base_pose: BasePose, seed: np.ndarray, angle: float, T_handle_tool: np.ndarray,
              obstacles: Sequence[tuple[np.ndarray, Sequence[float]]]) -> np.ndarray:
    """Arm angles holding the handle at `angle`, found along the arc from the closed door."""
    q = _hold(hinge, base_pose, 0.0, T_handle_tool, seed, obstacles)
    angles = np.linspace(0.0, angle, max(1, math.ceil(angle / ARC_STEP - 1e-9)) + 1)
    return _arc(hinge, base_pose, q, T_handle_tool, angles, obstacles)[-1]


def _plan_from_seed(hinge: DoorHinge, base_pose: BasePose, q_start: np.ndarray, seed: np.ndarray, start: float,
                    target: float, T_handle_tool: np.ndarray,
                    obstacles: Sequence[tuple[np.ndarray, Sequence[float]]], at_least: float | None = None) -> DoorPlan:
    """A door plan for one grasp offset and one IK seed at the handle (Unreachable if any part fails; with
    `at_least`, an arc stopping short past that angle makes a plan to where it stopped)."""
    q_hold = _hold(hinge, base_pose, start, T_handle_tool, seed, obstacles)
    steps = max(1, math.ceil(abs(target - start) / ARC_STEP - 1e-9))
    angles = np.linspace(start, target, steps + 1)
    arc_q = _arc(hinge, base_pose, q_hold, T_handle_tool, angles, obstacles, at_least)
    angles = angles[:len(arc_q) + 1]
    target = float(angles[-1])
    q_end = arc_q[-1] if arc_q else q_hold
    back_q, back_home = retreat_path(hinge, base_pose, q_end, target, T_handle_tool, obstacles)
    # the approach is a way off the handle backwards: along the normal for a closed door
    off_q, out_home = retreat_path(hinge, base_pose, q_hold, start, T_handle_tool, obstacles)
    rest = out_home[-1]  # the reverse of a way home: from the tucked rest out to the handle
    to_rest = joint_path(np.asarray(q_start, dtype=float), rest) if np.any(np.abs(q_start - rest) > 1e-6) else []
    pre_points = [*to_rest, *out_home[::-1][1:], off_q[-1]]
    grasp_points = [*off_q[::-1][1:], q_hold]
    arc_times = [abs(a1 - a0) / DOOR_SPEED for a0, a1 in zip(angles[:-1], angles[1:], strict=True)]
    pre_grasp = timed(pre_points, q_start)
    grasp = timed(grasp_points, pre_grasp.end, [0.3] * len(grasp_points))
    arc = timed(arc_q, q_hold, arc_times) if arc_q else timed([q_hold], q_hold)
    retreat = timed([*back_q, *back_home], q_end, [0.3] * len(back_q) + [0.0] * len(back_home))
    prev = np.asarray(q_start, dtype=float)
    for label, traj in (("pre-grasp", pre_grasp), ("grasp", grasp), ("arc", arc), ("retreat", retreat)):
        check_jumps(prev, traj.positions, f"{hinge.container}: {label}")
        prev = traj.end
    return DoorPlan(
        container=hinge.container, base_pose=tuple(base_pose), start_angle=float(start), target_angle=float(target),
        T_handle_tool=T_handle_tool, open_opening=OPEN_OPENING,
        grasp_opening=GRASP_OPENING, pre_grasp=pre_grasp, grasp=grasp, arc=arc,
        arc_angles=angles, retreat=retreat,
    )


def door_open_plan(
    hinge: DoorHinge,
    base_pose: BasePose,
    q_start: np.ndarray,
    target_angle: float,
    close: bool = False,
    current_angle: float | None = None,
    scene: Scene | None = None,
    grasp: np.ndarray | None = None,
    at_least: float | None = None,
) -> DoorPlan:
    """Plan to open a door from current_angle (default 0) to target_angle, or, with close, from the open
    current_angle (default target_angle) back to 0; `grasp` (T_handle_tool) fixes the hand on the handle, e.g.
    to close with an opening plan's grasp; `at_least` takes an opening that stops short past that angle (its
    plan's target_angle is where it stops). Raises Unreachable naming the container and the angle reached."""
    target = float(np.clip(target_angle, 0.0, hinge.max_angle))
    if close:
        start, goal = (target if current_angle is None else float(current_angle)), 0.0
    else:
        start, goal = (0.0 if current_angle is None else float(current_angle)), target
    obstacles = arm_obstacles(scene, hinge, base_pose)
    q0 = np.asarray(q_start, dtype=float)
    failures: list[Unreachable] = []
    short: DoorPlan | None = None  # the widest plan that stopped short past `at_least`
    offsets = grasps(hinge) if grasp is None else [np.asarray(grasp)]
    for T_handle_tool in offsets:
        for seed in _seeds(q0):
            try:
                # the same IK branch as opening from closed: trace the arc up to `start`, unless the closed
                # door's handle is out of reach from here (a re-grasp from a second base pose)
                if start > 0.0:
                    with contextlib.suppress(Unreachable):
                        seed = _trace_to(hinge, base_pose, seed, start, T_handle_tool, obstacles)
                plan = _plan_from_seed(hinge, base_pose, q0, seed, start, goal, T_handle_tool, obstacles,
                                       None if close else at_least)
            except Unreachable as e:
                failures.append(e)
                continue
            if close or plan.target_angle >= goal - 1e-9:
                return plan
            if short is None or plan.target_angle > short.target_angle:
                short = plan
    if short is not None:
        return short
    best = best_failure(failures)
    raise Unreachable(str(best), best.reached)


def _seeds(q0: np.ndarray) -> list[np.ndarray]:
    """The standard seeds, then q0 if it is none of them (the same seeds as the approach search first, so a
    plan made there is found again from a tucked arm)."""
    out = [np.array(s) for s in ARM_SEEDS]
    if all(np.max(np.abs(q0 - o)) > 1e-6 for o in out):
        out.append(np.asarray(q0, dtype=float))
    return out


def best_failure(failures: Sequence[Unreachable]) -> Unreachable:
    """The most informative failure: the one that got the door furthest."""
    return max(failures, key=lambda e: e.reached)
