"""Closer looks: the wrist camera brought near a receptacle's surface, or to the opening of an open container,
where the scan from a viewpoint shows small things at too few pixels.

A look aims the camera's optical axis at a point of the receptacle from a set distance, pitched down onto it,
and plans a straight joint-space move there from the arm's angles. It is taken only if the whole move keeps the
arm clear of the walls, furniture and container bodies and the open door leaves (the same clearance model as a
door plan), and above the receptacle's surface by `SURFACE_MARGIN` over its footprint, where the objects stand
that the robot cannot see yet. The camera then holds still for `DWELL` so that a few frames see from there.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from services.manipulation.clearance import FREE_CLEARANCE, arm_samples, box_distance, leaf_boxes, scene_boxes
from services.manipulation.ik import BasePose, arm_ik
from services.manipulation.sequence import ArmDriver, DoorState, PrimitiveResult
from services.manipulation.trajectory import Trajectory, check_jumps, joint_path, timed
from services.manipulation.unreachable import Unreachable
from world.robot import ARM_HOME, ARM_TUCK, rot_z, trans
from world.scene import Receptacle, Scene

LOOK_DISTANCES = (0.45, 0.35, 0.55)  # m from the camera to the point looked at, tried in turn
LOOK_PITCHES = tuple(math.radians(a) for a in (55.0, 40.0, 70.0))  # camera axis below the horizontal
SURFACE_MARGIN = 0.2  # m the arm keeps above a surface it looks at: the objects on it stand up to ~0.15 m
FOOTPRINT_MARGIN = 0.05  # m the surface's footprint is widened by for that check
DWELL = 0.8  # s the camera holds still at the look: four frames of a 5 Hz camera
MAX_REACH = 1.1  # m from the base center to a point worth trying to look at


@dataclass(frozen=True)
class LookPlan:
    """A closer look: the arm's angles there, the point looked at and the camera's place (world), and the timed
    move with its dwell."""

    q: np.ndarray
    target: np.ndarray
    camera: np.ndarray
    trajectory: Trajectory


def look_targets(rec: Receptacle, base_xy: Sequence[float]) -> list[np.ndarray]:
    """Points on a receptacle's surface to look at, nearest first: the middle of its half facing the base, then
    its center (world, at the support surface)."""
    center = np.array([rec.center[0], rec.center[1], rec.bottom])
    c, s = math.cos(rec.yaw), math.sin(rec.yaw)
    to_base = np.asarray(base_xy[:2], dtype=float) - center[:2]
    local = np.array([c * to_base[0] + s * to_base[1], -s * to_base[0] + c * to_base[1]])
    half = np.asarray(rec.size[:2]) / 4.0  # the middle of the near half along each axis, toward the base
    shift_local = np.sign(local) * half * (np.abs(local) > 1e-9)
    near = center + np.array([c * shift_local[0] - s * shift_local[1], s * shift_local[0] + c * shift_local[1], 0.0])
    return [near, center]


def camera_places(target: np.ndarray, base_xy: Sequence[float]) -> list[tuple[np.ndarray, np.ndarray]]:
    """(camera position, axis) pairs looking at `target` from the base's side, by distance and pitch."""
    h = target[:2] - np.asarray(base_xy[:2], dtype=float)
    h = h / max(float(np.linalg.norm(h)), 1e-9)
    out = []
    for pitch in LOOK_PITCHES:
        axis = np.array([math.cos(pitch) * h[0], math.cos(pitch) * h[1], -math.sin(pitch)])
        out += [(target - d * axis, axis) for d in LOOK_DISTANCES]
    return out


def _over_surface(points: np.ndarray, rec: Receptacle) -> np.ndarray:
    """Which points stand over the receptacle's footprint (widened by FOOTPRINT_MARGIN): inside its box
    stretched to any height."""
    column = (rec.size[0] + 2 * FOOTPRINT_MARGIN, rec.size[1] + 2 * FOOTPRINT_MARGIN, np.inf)
    return box_distance(points, trans(rec.center[0], rec.center[1], 0.0) @ rot_z(rec.yaw), column) == 0.0


def arm_clear_of(q: np.ndarray, base_pose: BasePose, obstacles: Sequence[tuple[np.ndarray, Sequence[float]]],
                 rec: Receptacle) -> bool:
    """Whether the arm at q keeps clear of the obstacles and high enough over the receptacle's surface."""
    pts, radii = arm_samples(q, base_pose)
    if any(np.any(box_distance(pts, T, size) <= radii + FREE_CLEARANCE) for T, size in obstacles):
        return False
    over = _over_surface(pts, rec)
    return not np.any(pts[over, 2] - radii[over] < rec.bottom + SURFACE_MARGIN)


def look_plan(scene: Scene, receptacle: str, base_pose: BasePose, q_arm: np.ndarray,
              leaves: Sequence[tuple[str, float]] = ()) -> LookPlan:
    """The first clear closer look at a receptacle from this base pose (the doors in `leaves` open at their
    angles); Unreachable saying why if there is none."""
    rec = scene.receptacle(receptacle)
    base_xy = base_pose[:2]
    obstacles = [*scene_boxes(scene), *leaf_boxes(scene, leaves)]
    q_arm = np.asarray(q_arm, dtype=float)
    ik, tried, solved = arm_ik(), 0, 0
    for target in look_targets(rec, base_xy):
        if float(np.linalg.norm(target[:2] - np.asarray(base_xy))) > MAX_REACH:
            continue
        for place, axis in camera_places(target, base_xy):
            tried += 1
            res = ik.camera_pose_ik(place, axis, base_pose, seeds=[q_arm, ARM_TUCK, ARM_HOME])
            if not res.success:
                continue
            solved += 1
            path = joint_path(q_arm, res.q)
            try:
                check_jumps(q_arm, path, f"look at {receptacle}")
            except Unreachable:
                continue
            if all(arm_clear_of(q, base_pose, obstacles, rec) for q in path):
                move = timed(path, q_arm)
                hold = Trajectory(move.names, np.append(move.times, move.times[-1] + DWELL),
                                  np.vstack([move.positions, res.q]))
                return LookPlan(res.q, target, place, hold)
    raise Unreachable(f"look at {receptacle}: no clear camera place within reach from ({base_pose[0]:.2f}, "
                      f"{base_pose[1]:.2f}) ({solved} of {tried} solved by IK, none clear of the furniture "
                      f"and {SURFACE_MARGIN:.2f} m over the surface)")


def look_primitive(driver: ArmDriver, scene: Scene, receptacle: str, base_pose: BasePose, q_arm: np.ndarray,
                   doors: dict[str, DoorState], now: float) -> PrimitiveResult:
    """Plan and run a closer look at a receptacle from the base pose the robot believes it has (the doors it
    left open are obstacles at their angles); the camera holds still there until the next primitive."""
    try:
        plan = look_plan(scene, receptacle, base_pose, q_arm, [(n, s.angle) for n, s in doors.items()])
    except (Unreachable, KeyError, ValueError) as exc:
        return PrimitiveResult(False, str(exc), now)
    s = driver.trajectory(plan.trajectory)
    return PrimitiveResult(s.success, s.message if not s.success else f"looked at {receptacle} from "
                           f"{float(np.linalg.norm(plan.target - plan.camera)):.2f} m", s.end_time)
