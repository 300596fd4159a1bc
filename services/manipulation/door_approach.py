"""The door approach search: a base pose in front of a container from which the door opens to an angle, robustly."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

import numpy as np

from services.manipulation.clearance import FreeFn, clear_sweep
from services.manipulation.door_plans import best_failure, door_open_plan
from services.manipulation.handle_grasps import grasps, tool_target
from services.manipulation.ik import BasePose, arm_ik, singular
from services.manipulation.unreachable import Unreachable
from world.robot import ARM_HOME, ARM_SEEDS
from world.scene import DoorHinge, Scene, door_pose

POSE_ERRORS = ((0.015, 0.0, 0.0), (-0.015, 0.0, 0.0), (0.0, 0.015, 0.0), (0.0, -0.015, 0.0), (0.0, 0.0, 0.02),
               (0.0, 0.0, -0.02))  # base pose errors (m, m, rad) an approach pose must tolerate
DIAGONAL_ERRORS = ((0.015, 0.015, 0.0), (0.015, -0.015, 0.0), (-0.015, 0.015, 0.0), (-0.015, -0.015, 0.0))
START_ERRORS = (0.04, -0.04)  # rad a door already open may be off the angle it was planned to be left at
MAX_APPROACH_PLANS = 30  # full door plans tried per opening angle before settling for a narrower one
APPROACH_MARGIN = 0.1  # rad of door opening a chosen approach pose can do beyond the target
APPROACH_FRONT = np.arange(0.45, 1.26, 0.1)  # m from the container's front to the base center
REGRASP_FRONT = np.arange(0.45, 1.66, 0.1)  # the same for a door already open: its handle stands out further
APPROACH_SIDE = np.arange(-0.9, 0.91, 0.1)  # m sideways toward the handle side
APPROACH_YAW = tuple(math.radians(a) for a in range(-90, 91, 15))  # off facing the container


def _approach_candidates(hinge: DoorHinge, scene: Scene | None, start: float = 0.0) -> Iterator[BasePose]:
    """Base poses in front of the container, nearest to a nominal stance at the handle (of the door at
    `start`) first."""
    T_closed, T_h = door_pose(hinge, 0.0)[1], door_pose(hinge, start)[1]
    normal = T_closed[:3, 1]  # out of the closed container
    front_yaw = math.atan2(-normal[1], -normal[0])  # facing the container
    across = hinge.T_world_hinge[:3, 0]  # from the hinge toward the handle, along the closed door
    face = hinge.T_world_hinge[:3, 3]
    handle_side = float((T_h[:3, 3] - face) @ across)
    nominal = 0.75 + max(0.0, float((T_h[:3, 3] - T_closed[:3, 3]) @ normal))  # as far off the handle as when closed
    cands = []
    for f in (APPROACH_FRONT if start <= 0.0 else REGRASP_FRONT):
        for s in APPROACH_SIDE:
            for dyaw in APPROACH_YAW:
                p = face + normal * f + across * s
                cost = abs(f - nominal) + abs(s - handle_side) + 0.3 * abs(dyaw)
                cands.append((cost, (float(p[0]), float(p[1]), math.remainder(front_yaw + dyaw, 2 * math.pi))))
    for _, pose in sorted(cands, key=lambda c: c[0]):
        yield pose


def _coarse_reach(hinge: DoorHinge, base_pose: BasePose, top: float, start: float = 0.0) -> float:
    """Quick test without collisions: the widest angle (up to `top`) some grasp follows a coarse arc to from
    `start`, off the wrist singularity (-1: the handle at `start` is out of reach)."""
    ik = arm_ik()
    if not ik.solve(door_pose(hinge, start)[1], base_pose, orientation_weight=0.0).success:
        return -1.0
    best = -1.0
    arc = np.linspace(start, top, max(2, math.ceil((top - start) / 0.1)) + 1)
    for T_handle_tool in grasps(hinge):
        for seed in ARM_SEEDS:
            q: np.ndarray = np.array(seed)
            for i, a in enumerate(arc):
                res = ik.solve(tool_target(hinge, float(a), T_handle_tool), base_pose, seeds=[q])
                if not res.success or singular(res.q) or (i > 0 and math.sin(res.q[4]) * math.sin(q[4]) <= 0.0):
                    break
                q = res.q
                best = max(best, float(a))
            if best >= top - 1e-9:
                return best
    return best


def door_approach(
    hinge: DoorHinge,
    angles: Sequence[float],
    scene: Scene | None = None,
    free: FreeFn | None = None,
    q_start: np.ndarray | None = None,
    margin: float = APPROACH_MARGIN,
    start: float = 0.0,
) -> tuple[BasePose, float]:
    """Base pose in front of a container, clear of the door's sweep, for the first of `angles` (widest
    first) that some pose opens the door (closed, or already open to `start`: a re-grasp) to with margin
    to spare (slack for closing a door left a little
    further open than asked), and that angle. Candidates go nearest a nominal stance first; each one's
    clear sweep and coarse arc are measured once for all angles, and full plans are made only for the
    candidates that pass both, at most MAX_APPROACH_PLANS new ones per angle, after those whose plan for
    a wider angle got past this one. A pose is taken only if the door
    also opens to the angle with the base a little off it (odometry, the controller's tolerance); if
    no pose is that robust, the first that opens the door at all."""
    q0 = np.array(ARM_HOME) if q_start is None else np.asarray(q_start, dtype=float)
    from_angle = start if start > 0.0 else None
    goals = [g for g in (float(np.clip(a, 0.0, hinge.max_angle)) for a in angles) if g > start + 1e-9]
    if not goals:
        raise Unreachable(f"{hinge.container}: no angle to open to beyond {start:.2f} rad")
    top = min(max(goals) + margin, hinge.max_angle)
    candidates = list(_approach_candidates(hinge, scene, start))
    sweep: dict[int, float] = {}
    arc: dict[int, float] = {}
    failures: list[Unreachable] = []
    got: dict[int, float] = {}  # door angle a full plan from candidate i got to
    fragile: tuple[BasePose, float] | None = None
    for goal in goals:
        reach = min(goal + margin, hinge.max_angle)
        plans = 0
        # candidates whose plan for a wider angle already got past this one go first
        ahead = sorted((i for i, a in got.items() if a >= reach - 1e-9), key=lambda i: -got[i])
        for i in [*ahead, *sorted(set(range(len(candidates))) - set(ahead))]:
            pose = candidates[i]
            if plans >= MAX_APPROACH_PLANS:  # the budget counts the candidates in the nominal order only
                break
            if got.get(i, math.inf) < reach - 1e-9:  # a plan to a wider angle stopped short of this one
                continue
            if i not in sweep:
                sweep[i] = clear_sweep(pose, hinge, top, scene, free, start)
            if sweep[i] < reach - 1e-9:
                continue
            if i not in arc:
                arc[i] = _coarse_reach(hinge, pose, top, start)
            if arc[i] < reach - 1e-9:
                continue
            plans += i not in got
            try:
                door_open_plan(hinge, pose, q0, reach, current_angle=from_angle, scene=scene)
            except Unreachable as e:
                failures.append(e)
                got[i] = max(got.get(i, -1.0), e.reached)
                continue
            got[i] = max(got.get(i, -1.0), reach)
            if _robust(hinge, pose, q0, goal, scene, from_angle):
                return pose, goal
            fragile = fragile or (pose, goal)
    if fragile is not None:  # no pose opens the door a few cm or a degree off it: the first that opens it at all
        return fragile
    best = str(best_failure(failures)) if failures else "none within reach of the handle and clear of the door's sweep"
    since = f" from {start:.2f} rad" if start > 0.0 else ""
    raise Unreachable(f"{hinge.container}: no base pose in free space opens the door{since} to {goals[-1]:.2f} rad "
                      f"(+{margin:.2f} rad to spare; {len(failures)} poses tried; best: {best})")


def _robust(hinge: DoorHinge, pose: BasePose, q0: np.ndarray, angle: float, scene: Scene | None,
            start: float | None = None) -> bool:
    """Whether the door plan (from `start`) to `angle` also succeeds from base poses a little off `pose` (and,
    re-grasping a door already open, from the door a little off `start` and the base off diagonally)."""
    errors = [(*e, 0.0) for e in POSE_ERRORS]
    if start is not None:
        errors += [(*e, 0.0) for e in DIAGONAL_ERRORS] + [(0.0, 0.0, 0.0, d) for d in START_ERRORS]
    for dx, dy, dyaw, dstart in errors:
        try:
            door_open_plan(hinge, (pose[0] + dx, pose[1] + dy, pose[2] + dyaw), q0, angle,
                           current_angle=None if start is None else start + dstart, scene=scene)
        except Unreachable:
            return False
    return True


def door_approach_pose(hinge: DoorHinge, target_angle: float, scene: Scene | None = None, free: FreeFn | None = None,
                       q_start: np.ndarray | None = None, margin: float = APPROACH_MARGIN,
                       fallback_angles: Sequence[float] = ()) -> BasePose:
    """The base pose of `door_approach` for the target angle, or else the first fallback angle it can."""
    return door_approach(hinge, [target_angle, *fallback_angles], scene, free, q_start, margin)[0]
