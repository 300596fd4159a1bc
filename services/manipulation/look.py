"""Closer looks: the wrist camera brought near a receptacle's surface, or to the opening of an open container,
where the scan from a viewpoint shows small things at too few pixels.

A look aims the camera's optical axis at a point of the receptacle's near half from a set distance, pitched down
onto it, and plans a straight joint-space move there from the arm's angles; then, where the arm can, a second,
steeper view of its far half, which sees behind the things standing in front (a knife behind a loaf). A move is
taken only if it keeps the arm clear of the walls, furniture and container bodies and the open door leaves (the
same clearance model as a door plan), and above the receptacle's surface by `SURFACE_MARGIN` over its
footprint, where the objects stand that the robot cannot see yet. The camera holds still for `DWELL` at each
view so that a few frames see from there.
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
FAR_PITCHES = tuple(math.radians(a) for a in (70.0, 55.0))  # the second view's: steep, over the things in front
SURFACE_MARGIN = 0.2  # m the arm keeps above a surface it looks at: the objects on it stand up to ~0.15 m
FOOTPRINT_MARGIN = 0.05  # m the surface's footprint is widened by for that check
DWELL = 0.8  # s the camera holds still at the look: four frames of a 5 Hz camera
MAX_REACH = 1.1  # m from the base center to a point worth trying to look at


@dataclass(frozen=True)
class LookView:
    """One view of a look: the arm's angles there, the point looked at and the camera's place (world)."""

    q: np.ndarray
    target: np.ndarray
    camera: np.ndarray


@dataclass(frozen=True)
class LookPlan:
    """A closer look: its views in order (one or two) and the timed move through them, holding at each."""

    views: tuple[LookView, ...]
    trajectory: Trajectory

    @property
    def q(self) -> np.ndarray:
        """The arm's angles where the look ends."""
        return self.views[-1].q

    @property
    def target(self) -> np.ndarray:
        """The point the last view looks at."""
        return self.views[-1].target

    @property
    def camera(self) -> np.ndarray:
        """The camera's place at the last view."""
        return self.views[-1].camera


def look_targets(rec: Receptacle, base_xy: Sequence[float]) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Points on a receptacle's surface to look at (world, at the support surface): for the first view the
    middle of its half facing the base, then its center; for the second the middle of its far half, then its
    center."""
    center = np.array([rec.center[0], rec.center[1], rec.bottom])
    c, s = math.cos(rec.yaw), math.sin(rec.yaw)
    to_base = np.asarray(base_xy[:2], dtype=float) - center[:2]
    local = np.array([c * to_base[0] + s * to_base[1], -s * to_base[0] + c * to_base[1]])
    half = np.asarray(rec.size[:2]) / 4.0  # the middle of the near half along each axis, toward the base
    shift_local = np.sign(local) * half * (np.abs(local) > 1e-9)
    shift = np.array([c * shift_local[0] - s * shift_local[1], s * shift_local[0] + c * shift_local[1], 0.0])
    return [center + shift, center], [center - shift, center]


def camera_places(target: np.ndarray, base_xy: Sequence[float], pitches: Sequence[float] = LOOK_PITCHES
                  ) -> list[tuple[np.ndarray, np.ndarray]]:
    """(camera position, axis) pairs looking at `target` from the base's side, by pitch and distance."""
    h = target[:2] - np.asarray(base_xy[:2], dtype=float)
    h = h / max(float(np.linalg.norm(h)), 1e-9)
    out = []
    for pitch in pitches:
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


def _first_view(rec: Receptacle, targets: Sequence[np.ndarray], pitches: Sequence[float],
                base_pose: BasePose, q_from: np.ndarray, obstacles: Sequence[tuple[np.ndarray, Sequence[float]]],
                counts: list[int]) -> tuple[LookView, list[np.ndarray]] | None:
    """The first view of the targets (in order, by pitch and distance) that IK reaches from q_from by a move
    that keeps the arm clear, with that move; counts[0] and [1] are raised by the places tried and solved."""
    ik = arm_ik()
    for target in targets:
        if float(np.linalg.norm(target[:2] - np.asarray(base_pose[:2]))) > MAX_REACH:
            continue
        for place, axis in camera_places(target, base_pose[:2], pitches):
            counts[0] += 1
            res = ik.camera_pose_ik(place, axis, base_pose, seeds=[q_from, ARM_TUCK, ARM_HOME])
            if not res.success:
                continue
            counts[1] += 1
            path = joint_path(q_from, res.q)
            try:
                check_jumps(q_from, path, f"look at {rec.name}")
            except Unreachable:
                continue
            if all(arm_clear_of(q, base_pose, obstacles, rec) for q in path):
                return LookView(res.q, target, place), path
    return None


def look_plan(scene: Scene, receptacle: str, base_pose: BasePose, q_arm: np.ndarray,
              leaves: Sequence[tuple[str, float]] = ()) -> LookPlan:
    """The first clear closer look at a receptacle's near half from this base pose (the doors in `leaves` open
    at their angles), then a steeper one of its far half if the arm can reach one clear from there; Unreachable
    saying why if there is no first."""
    rec = scene.receptacle(receptacle)
    obstacles = [*scene_boxes(scene), *leaf_boxes(scene, leaves)]
    q_arm = np.asarray(q_arm, dtype=float)
    near, far = look_targets(rec, base_pose[:2])
    counts = [0, 0]
    first = _first_view(rec, near, LOOK_PITCHES, base_pose, q_arm, obstacles, counts)
    if first is None:
        raise Unreachable(f"look at {receptacle}: no clear camera place within reach from ({base_pose[0]:.2f}, "
                          f"{base_pose[1]:.2f}) ({counts[1]} of {counts[0]} solved by IK, none clear of the "
                          f"furniture and {SURFACE_MARGIN:.2f} m over the surface)")
    views, points, holds = [first[0]], list(first[1]), [len(first[1]) - 1]
    second = _first_view(rec, far, FAR_PITCHES, base_pose, first[0].q, obstacles, [0, 0])
    if second is not None:
        views.append(second[0])
        points += second[1]
        holds.append(len(points) - 1)
    return LookPlan(tuple(views), _held(points, q_arm, holds))


def _held(points: list[np.ndarray], q_start: np.ndarray, holds: Sequence[int]) -> Trajectory:
    """The timed move through the points, holding still for DWELL at each point whose index is in `holds`."""
    move = timed(points, q_start)
    times, positions, shift = [], [], 0.0
    for i, (t, q) in enumerate(zip(move.times, move.positions, strict=True)):
        times.append(t + shift)
        positions.append(q)
        if i in holds:
            shift += DWELL
            times.append(t + shift)
            positions.append(q)
    return Trajectory(move.names, np.array(times), np.array(positions))


def look_primitive(driver: ArmDriver, scene: Scene, receptacle: str, base_pose: BasePose, q_arm: np.ndarray,
                   doors: dict[str, DoorState], now: float) -> PrimitiveResult:
    """Plan and run a closer look at a receptacle from the base pose the robot believes it has (the doors it
    left open are obstacles at their angles); the camera holds still there until the next primitive."""
    try:
        plan = look_plan(scene, receptacle, base_pose, q_arm, [(n, s.angle) for n, s in doors.items()])
    except (Unreachable, KeyError, ValueError) as exc:
        return PrimitiveResult(False, str(exc), now)
    s = driver.trajectory(plan.trajectory)
    views = ", ".join(f"{float(np.linalg.norm(v.target - v.camera)):.2f} m" for v in plan.views)
    return PrimitiveResult(s.success, s.message if not s.success else f"looked at {receptacle} from {views}",
                           s.end_time)
