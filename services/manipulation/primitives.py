"""Arm motion primitives as pure planning: camera scan configurations, door approach poses and door plans.

Numpy in, numpy out: the caller executes the trajectories (joint names, times, positions) and the
grasp and release between them.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Literal

import numpy as np

from services.manipulation.ik import ArmIK, BasePose
from world.robot import (
    ARM_HOME,
    ARM_JOINTS,
    ARM_LINKS,
    ARM_SEEDS,
    ARM_TUCK,
    CAMERA_OPTICAL_FRAME,
    RobotParams,
    T_world_base,
    rot_z,
    trans,
)
from world.scene import DoorHinge, Scene, door_hinge, door_pose, room_solids

ScanDirection = Literal["forward", "up", "down", "left", "right", "over"]
FreeFn = Callable[[float, float], bool]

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
OPEN_OPENING = 0.03  # m per finger while approaching and leaving the handle
GRASP_OPENING = 0.02  # m per finger closed around the 0.02 m handle bar
MIN_WRIST_SIN = 0.1  # |sin q5|, off the wrist singularity (holding a door, the arm locks when crossing it)
MIN_ELBOW_SIN = 0.2  # |sin q3|, off the stretched-arm singularity
MAX_JUMP = 0.5  # rad between consecutive trajectory points
RETREAT_SLACK = (0.02, 0.1)  # m, rad of IK error a retreat waypoint may have (the hand holds nothing)
RETREAT_MOVES: tuple[tuple[tuple[str, float], ...], ...] = (  # ways off the released handle (m)
    (("back", 0.12),),
    (("back", 0.06), ("edge", 0.2)),
    (("back", 0.06), ("edge", 0.2), ("back", 0.15)),
    (("down", 0.12), ("edge", 0.25)),
    (("down", 0.12), ("edge", 0.25), ("back", 0.15)),
    (("down", 0.12),),
)
STOW_ORDERS = (  # joint groups (by index) moved to the home angles one after another, in these orders
    ((1,), (0,), (2,), (3, 4, 5)), ((2,), (1,), (0,), (3, 4, 5)), ((0,), (1,), (2,), (3, 4, 5)),
)
SCAN_REACH_STEPS = 7  # camera places tried from tucked to home for a scan configuration
ARC_STEP = 0.05  # rad of door angle between arc waypoints
SHORT_BACKOFF = 0.05  # rad an opening that stops short ends before the angle where the arc fails
DOOR_SPEED = 0.3  # rad/s of door angle while pulling or pushing
JOINT_SPEED = 0.4  # fraction of each joint's velocity limit in free motion
MIN_SEGMENT = 0.1  # s between trajectory points at least
# (yaw off the door's normal, tip) of the tool axis, tried in turn: level first; for handles at least
# TIPPED_GRASP_HEIGHT high, tipped 25° up from below after, which keeps the wrist off its singularity as a
# held door swings wide (a level hold locks a 0.7 m fridge leaf at 0.75-0.9 rad). Tipped 40°, the palm's
# edge pressed on the upright bar (the arm stopped 0.012 rad short of the grasp); from below a low
# cabinet handle, the pre-grasp move ran into something the plan does not model.
LEVEL_GRASPS = tuple((math.radians(t), 0.0) for t in (0, -25, 25, -45, 45))
TIPPED_GRASPS = tuple((math.radians(t), math.radians(-25)) for t in (0, -25, 25))
TIPPED_GRASP_HEIGHT = 0.9  # m
ARM_CLEARANCE = 0.015  # m between the arm's link cylinders and the door leaf or furniture, holding the door
FREE_CLEARANCE = 0.03  # m, the same off the handle, where the arm moves faster and lags its setpoints more
BASE_CLEARANCE = 0.05  # m between the base footprint and the door's sweep or furniture
TURN_SAMPLES = 24  # headings at which a turn in place is checked
TURN_CLEARANCE = 0.02  # m the tucked arm keeps from furniture while the base turns in place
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


class Unreachable(RuntimeError):
    """A motion the arm cannot make from the given base pose (the message says what and where); `reached`
    is the door angle a door plan got to before failing (-1 if it failed before moving the door)."""

    def __init__(self, message: str, reached: float = -1.0) -> None:
        super().__init__(message)
        self.reached = reached


@dataclass(frozen=True)
class Trajectory:
    """An arm trajectory: joint names, times from its start (s) and positions (N x 6)."""

    names: list[str]
    times: np.ndarray
    positions: np.ndarray

    @property
    def duration(self) -> float:
        """Time of the last point."""
        return float(self.times[-1])

    @property
    def end(self) -> np.ndarray:
        """Positions at the last point."""
        return self.positions[-1]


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


@cache
def arm_ik() -> ArmIK:
    """The shared IK model of the packaged robot."""
    return ArmIK()


# ---------------------------------------------------------------------------------------------- scanning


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


# ---------------------------------------------------------------------------------------------- geometry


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


def box_distance(points: np.ndarray, T_world_box: np.ndarray, size: Sequence[float]) -> np.ndarray:
    """Distance of each point (N x 3) to a box (0 inside)."""
    local = (points - T_world_box[:3, 3]) @ T_world_box[:3, :3]
    excess = np.maximum(np.abs(local) - np.asarray(size) / 2.0, 0.0)
    return np.linalg.norm(excess, axis=1)


def scene_boxes(scene: Scene) -> list[tuple[np.ndarray, tuple[float, float, float]]]:
    """World pose and size of the room's walls and every furniture and container body box."""
    out = [(s.pose, s.size) for s in room_solids(scene.room) if s.name.startswith("wall")]
    for b in (*scene.furniture, *scene.containers):
        T = trans(*b.center) @ rot_z(b.yaw)
        out.append((T, b.size))
    return out


def arm_obstacles(scene: Scene | None, hinge: DoorHinge, base_pose: BasePose
                  ) -> list[tuple[np.ndarray, tuple[float, float, float]]]:
    """What the arm must keep clear of while it works a door: walls, bodies, and the other doors' handles
    (closed: they stand off the fronts, and a double door's two handles are a hand's width apart)."""
    if scene is None:
        return []
    handles = []
    for c in scene.containers:
        if c.name != hinge.container:
            other = door_hinge(c)
            handles.append((door_pose(other, 0.0)[1], other.handle_size))
    return _near(scene_boxes(scene) + handles, base_pose)


@cache
def _hand_points(opening: float) -> np.ndarray:
    """Points filling the palm and the two fingers at an opening, in the last arm link (N x 3)."""
    params = RobotParams()
    px, py = params.palm_size
    g = np.stack(np.meshgrid(np.linspace(-0.5, 0.5, 3), np.linspace(-0.5, 0.5, 5), np.linspace(0.0, 1.0, 4)), -1)
    palm = g.reshape(-1, 3) * (px, py, params.palm_length)
    fx, fy = params.finger_size
    f = np.stack(np.meshgrid(np.linspace(-0.5, 0.5, 2), [0.0], np.linspace(0.0, 1.0, 4)), -1).reshape(-1, 3)
    fingers = [f * (fx, 0.0, params.finger_length) + (0.0, side * (opening + fy / 2), params.palm_length)
               for side in (1.0, -1.0)]
    return np.vstack([palm, *fingers])


@cache
def _link_fractions() -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """Sample fractions along each link's two DH segments (along x by a, then to the next joint)."""
    params = RobotParams()
    out = []
    for row in params.dh[1:]:
        out.append((np.linspace(0.0, 1.0, max(2, int(row.a / 0.03) + 1)),
                    np.linspace(0.0, 1.0, max(2, int(row.d / 0.03) + 1))))
    return tuple(out)


def arm_samples(q: np.ndarray, base_pose: BasePose, opening: float = GRASP_OPENING) -> tuple[np.ndarray, np.ndarray]:
    """Points along the arm's links and in the hand (N x 3, world) and the clearance radius of each."""
    params = RobotParams()
    ik = arm_ik()
    ik.forward(q, base_pose)
    frames = [ik.robot.get_T_world_frame(n) for n in ARM_LINKS]
    pts: list[np.ndarray] = []
    radii: list[np.ndarray] = []
    for i, (T, (ta, td)) in enumerate(zip(frames[:-1], _link_fractions(), strict=True)):
        p0, p2 = T[:3, 3], frames[i + 1][:3, 3]
        p1 = p0 + T[:3, 0] * params.dh[i + 1].a
        seg = np.vstack([p0 + np.outer(ta, p1 - p0), p1 + np.outer(td, p2 - p1)])
        pts.append(seg)
        radii.append(np.full(len(seg), params.arm_radius[i]))
    last = frames[-1]
    hand = _hand_points(opening) @ last[:3, :3].T + last[:3, 3]
    return np.vstack([*pts, hand]), np.concatenate([*radii, np.zeros(len(hand))])


def base_samples(base_pose: BasePose, params: RobotParams | None = None) -> np.ndarray:
    """Points filling the base body and the mast (N x 3, world)."""
    p = params or RobotParams()
    gx, gy, gz = np.meshgrid(np.linspace(-0.5, 0.5, 12), np.linspace(-0.5, 0.5, 10), np.linspace(0, 1, 3))
    body = np.column_stack([gx.ravel() * p.base_length, gy.ravel() * p.base_width,
                            p.base_clearance + gz.ravel() * p.base_height])
    top = p.base_clearance + p.base_height
    mx, my, mz = np.meshgrid(np.linspace(-0.5, 0.5, 3), np.linspace(-0.5, 0.5, 3), np.linspace(0, 1, 4))
    mast = np.column_stack([p.mast_x + mx.ravel() * p.mast_size, my.ravel() * p.mast_size,
                            top + mz.ravel() * (p.mast_top - top)])
    local = np.vstack([body, mast])
    T = T_world_base(*base_pose)
    return local @ T[:3, :3].T + T[:3, 3]


def leaf_pose(hinge: DoorHinge, angle: float) -> np.ndarray:
    """World pose of the door leaf at an angle."""
    return door_pose(hinge, angle)[0]


def _near(boxes: Sequence[tuple[np.ndarray, Sequence[float]]], base_pose: BasePose,
          reach: float = 1.4) -> list[tuple[np.ndarray, Sequence[float]]]:
    """The boxes that come within the arm's reach of a base pose."""
    center = np.array([base_pose[0], base_pose[1], 0.8])
    return [(T, size) for T, size in boxes
            if float(box_distance(center[None, :], T, size)[0]) < reach]


def arm_clear(q: np.ndarray, base_pose: BasePose, hinge: DoorHinge, angle: float,
              obstacles: Sequence[tuple[np.ndarray, Sequence[float]]] = (), opening: float = GRASP_OPENING,
              clearance: float = ARM_CLEARANCE) -> bool:
    """Whether the arm at q (fingers at an opening) stays clear of the door leaf at `angle` and the obstacles."""
    pts, radii = arm_samples(q, base_pose, opening)
    boxes = [(leaf_pose(hinge, angle), hinge.leaf_size), *obstacles]
    return all(np.all(box_distance(pts, T, size) > radii + clearance) for T, size in boxes)


@cache
def _tucked_turn() -> tuple[np.ndarray, np.ndarray]:
    """Points (and clearance radii) the tucked arm passes through over a full turn of a base at the origin."""
    pts, radii = zip(*(arm_samples(np.array(ARM_TUCK), (0.0, 0.0, float(yaw)), OPEN_OPENING)
                       for yaw in np.linspace(0.0, 2 * math.pi, TURN_SAMPLES, endpoint=False)), strict=True)
    return np.vstack(pts), np.concatenate(radii)


def turn_clear(x: float, y: float, scene: Scene, leaves: Sequence[tuple[str, float]] = ()) -> bool:
    """Whether the base can turn in place at (x, y) without the tucked arm touching walls, furniture,
    container bodies or door leaves at the given (container, angle) places."""
    return _turn_clear(x, y, scene_boxes(scene) + leaf_boxes(scene, leaves))


def leaf_boxes(scene: Scene, leaves: Sequence[tuple[str, float]]
               ) -> list[tuple[np.ndarray, tuple[float, float, float]]]:
    """World pose and size of container door leaves at the given (container, angle) places."""
    out = []
    for name, angle in leaves:
        hinge = door_hinge(scene.container(name))
        out.append((door_pose(hinge, float(angle))[0], hinge.leaf_size))
    return out


def _turn_clear(x: float, y: float, boxes: Sequence[tuple[np.ndarray, Sequence[float]]]) -> bool:
    """turn_clear against given scene boxes."""
    pts, radii = _tucked_turn()
    world = pts + (x, y, 0.0)
    return all(np.all(box_distance(world, T, size) > radii + TURN_CLEARANCE) for T, size in _near(boxes, (x, y, 0.0)))


def _in_room(pts: np.ndarray, scene: Scene | None, free: FreeFn | None, base_pose: BasePose) -> bool:
    """Whether base sample points keep clear of the room walls and furniture, the tucked arm can turn there,
    and the center is free."""
    if scene is not None:
        room = scene.room
        xy = pts[:, :2]
        if np.any(xy < BASE_CLEARANCE) or np.any(xy[:, 0] > room.size_x - BASE_CLEARANCE) \
                or np.any(xy[:, 1] > room.size_y - BASE_CLEARANCE):
            return False
        boxes = scene_boxes(scene)
        if any(np.any(box_distance(pts, T, size) < BASE_CLEARANCE) for T, size in boxes):
            return False
        if not _turn_clear(base_pose[0], base_pose[1], boxes):
            return False
    return free is None or free(base_pose[0], base_pose[1])


def _clear_of_door(pts: np.ndarray, hinge: DoorHinge, angle: float) -> bool:
    """Whether base sample points keep clear of the door leaf and handle at one angle."""
    T_leaf, T_handle = door_pose(hinge, float(angle))
    return not (np.any(box_distance(pts, T_leaf, hinge.leaf_size) < BASE_CLEARANCE)
                or np.any(box_distance(pts, T_handle, hinge.handle_size) < BASE_CLEARANCE))


def base_clear(base_pose: BasePose, hinge: DoorHinge, max_angle: float, scene: Scene | None = None,
               free: FreeFn | None = None) -> bool:
    """Whether the base stays clear of the door's sweep up to max_angle, the furniture and the room walls."""
    pts = base_samples(base_pose)
    sweep = np.linspace(0.0, max_angle, max(2, int(max_angle / 0.1) + 1))
    return all(_clear_of_door(pts, hinge, a) for a in sweep) and _in_room(pts, scene, free, base_pose)


def _clear_sweep(base_pose: BasePose, hinge: DoorHinge, top: float, scene: Scene | None,
                 free: FreeFn | None, start: float = 0.0) -> float:
    """The widest door angle (on a 0.05 rad grid from `start`, up to `top`) the base stays clear of the
    sweep to (-1: it stands in the door at `start`, the furniture or the walls)."""
    pts = base_samples(base_pose)
    if not _in_room(pts, scene, free, base_pose):
        return -1.0
    reached = -1.0
    for a in np.linspace(start, top, max(2, math.ceil((top - start) / 0.05)) + 1):
        if not _clear_of_door(pts, hinge, a):
            break
        reached = float(a)
    return reached


# ---------------------------------------------------------------------------------------------- trajectories


def _segment_time(q0: np.ndarray, q1: np.ndarray, speed: float = JOINT_SPEED) -> float:
    """Duration of a straight joint-space move at a fraction of the velocity limits."""
    vmax = np.array(RobotParams().arm_velocity) * speed
    return max(float(np.max(np.abs(q1 - q0) / vmax)), MIN_SEGMENT)


def timed(points: Sequence[np.ndarray], q_start: np.ndarray, min_times: Sequence[float] | None = None) -> Trajectory:
    """Trajectory through points from q_start, each segment timed by the joint speeds (or a minimum)."""
    times, t, prev = [], 0.0, np.asarray(q_start, dtype=float)
    for i, q in enumerate(points):
        dt = _segment_time(prev, q)
        if min_times is not None:
            dt = max(dt, min_times[i])
        t += dt
        times.append(t)
        prev = q
    return Trajectory(list(ARM_JOINTS), np.array(times), np.array(points, dtype=float))


def joint_path(q0: np.ndarray, q1: np.ndarray, max_jump: float = MAX_JUMP / 2) -> list[np.ndarray]:
    """Points of a straight joint-space move (q0 excluded), no joint stepping more than max_jump."""
    n = max(1, math.ceil(float(np.max(np.abs(q1 - q0))) / max_jump))
    return [q0 + (q1 - q0) * k / n for k in range(1, n + 1)]


def singular(q: np.ndarray) -> bool:
    """Whether arm angles are at the wrist (q5 = 0 or pi) or near the elbow (q3 = 0) singularity."""
    return abs(math.sin(float(q[4]))) < MIN_WRIST_SIN or abs(math.sin(float(q[2]))) < MIN_ELBOW_SIN


def _check_jumps(q_start: np.ndarray, points: Sequence[np.ndarray], what: str) -> None:
    """Raise Unreachable if consecutive points are more than MAX_JUMP apart in any joint."""
    prev = q_start
    for q in points:
        jump = float(np.max(np.abs(q - prev)))
        if jump > MAX_JUMP:
            raise Unreachable(f"{what}: the IK branch jumps by {jump:.2f} rad between waypoints")
        prev = q


def _solve_chain(targets: Sequence[np.ndarray], base_pose: BasePose, seed: np.ndarray, what: str,
                 free_hand: bool = False) -> list[np.ndarray]:
    """IK of a Cartesian waypoint chain, each solved from the previous solution. With `free_hand` (nothing
    held, e.g. backing off a released handle) a waypoint may be off by RETREAT_SLACK and near the wrist
    singularity, which only locks a held door."""
    ik, out, q = arm_ik(), [], seed
    for i, T in enumerate(targets):
        res = ik.solve(T, base_pose, seeds=[q])
        ok = res.success or (free_hand and res.position_error <= RETREAT_SLACK[0]
                             and res.orientation_error <= RETREAT_SLACK[1])
        if not ok:
            raise Unreachable(f"{what}: waypoint {i} not reachable (off by {res.position_error:.3f} m, "
                              f"{res.orientation_error:.3f} rad)")
        if float(np.max(np.abs(res.q - q))) > MAX_JUMP:
            raise Unreachable(f"{what}: waypoint {i} needs a joint jump of {np.max(np.abs(res.q - q)):.2f} rad")
        near_elbow = abs(math.sin(float(res.q[2]))) < MIN_ELBOW_SIN
        if near_elbow if free_hand else singular(res.q):
            raise Unreachable(f"{what}: waypoint {i} is near a singularity")
        out.append(res.q)
        q = res.q
    return out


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


def _retreat_targets(hinge: DoorHinge, angle: float, T_hold: np.ndarray,
                     moves: Sequence[tuple[str, float]]) -> list[np.ndarray]:
    """Tool poses of a piecewise straight retreat: 'back' along the tool axis, 'edge' past the door's free
    edge, 'down' along the bar; 4 points per piece."""
    leaf_x = door_pose(hinge, angle)[0][:3, 0]
    dirs = {"back": -T_hold[:3, 2], "edge": leaf_x, "down": np.array([0.0, 0.0, -1.0])}
    out, p = [], T_hold[:3, 3].copy()
    for direction, distance in moves:
        start = p.copy()
        for d in np.linspace(0.0, distance, 5)[1:]:
            T = T_hold.copy()
            T[:3, 3] = start + dirs[direction] * d
            out.append(T)
        p = out[-1][:3, 3]
    return out


def _home_paths(q: np.ndarray) -> Iterator[list[np.ndarray]]:
    """Joint-space ways to the tucked rest: through home (straight, folding the arm before turning the
    shoulder, or turning first), then one joint group after another."""
    home, tuck = np.array(ARM_HOME), np.array(ARM_TUCK)
    stow = joint_path(home, tuck)
    yield joint_path(q, home) + stow
    for fold in (home, tuck):
        folded, turned = fold.copy(), fold.copy()
        folded[0] = q[0]
        turned[0] = home[0]
        yield joint_path(q, folded) + joint_path(folded, turned) + joint_path(turned, home) + stow
    turned = q.copy()
    turned[0] = home[0]
    yield joint_path(q, turned) + joint_path(turned, home) + stow
    for order in STOW_ORDERS:  # home a joint group at a time (off a door held far out), then to the rest
        path, at = [], np.asarray(q, dtype=float)
        for joints in order:
            nxt = at.copy()
            nxt[list(joints)] = home[list(joints)]
            path += joint_path(at, nxt)
            at = nxt
        yield path + stow


def _retreat(hinge: DoorHinge, base_pose: BasePose, q_held: np.ndarray, angle: float, T_handle_tool: np.ndarray,
             obstacles: Sequence[tuple[np.ndarray, Sequence[float]]]) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Back the tool off the released handle (and around the door's edge if needed), then go home."""
    T_hold = tool_target(hinge, angle, T_handle_tool)
    problems = []
    for moves in RETREAT_MOVES:
        targets = _retreat_targets(hinge, angle, T_hold, moves)
        try:
            back_q = _solve_chain(targets, base_pose, q_held, f"{hinge.container}: retreat from the handle",
                                  free_hand=True)
        except Unreachable as e:
            problems.append(str(e))
            continue
        if not all(arm_clear(q, base_pose, hinge, angle, obstacles, OPEN_OPENING, FREE_CLEARANCE) for q in back_q):
            problems.append(f"{hinge.container}: the arm would hit the door backing off the handle at {angle:.2f} rad")
            continue
        for home in _home_paths(back_q[-1]):
            if all(arm_clear(q, base_pose, hinge, angle, obstacles, OPEN_OPENING, FREE_CLEARANCE) for q in home):
                return back_q, home
        problems.append(f"{hinge.container}: the arm would hit the door on its way back home at {angle:.2f} rad")
    raise Unreachable("; ".join(dict.fromkeys(problems)))


def retreat_from(hinge: DoorHinge, base_pose: BasePose, q_now: np.ndarray, angle: float,
                 scene: Scene | None = None) -> Trajectory:
    """The retreat off a just released handle planned from where the arm is (its measured angles) and the
    door's measured angle: the held arm settles a little off its plan, and a retreat planned from the plan
    would drag the door with the fingers."""
    q = np.asarray(q_now, dtype=float)
    obstacles = arm_obstacles(scene, hinge, base_pose)
    T_handle_tool = np.linalg.inv(door_pose(hinge, angle)[1]) @ arm_ik().forward(q, base_pose)
    back_q, home = _retreat(hinge, base_pose, q, angle, T_handle_tool, obstacles)
    return timed([*back_q, *home], q, [0.3] * len(back_q) + [0.0] * len(home))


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
    back_q, back_home = _retreat(hinge, base_pose, q_end, target, T_handle_tool, obstacles)
    # the approach is a way off the handle backwards: along the normal for a closed door
    off_q, out_home = _retreat(hinge, base_pose, q_hold, start, T_handle_tool, obstacles)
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
        _check_jumps(prev, traj.positions, f"{hinge.container}: {label}")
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
    best = _best_failure(failures)
    raise Unreachable(str(best), best.reached)


def _seeds(q0: np.ndarray) -> list[np.ndarray]:
    """The standard seeds, then q0 if it is none of them (the same seeds as the approach search first, so a
    plan made there is found again from a tucked arm)."""
    out = [np.array(s) for s in ARM_SEEDS]
    if all(np.max(np.abs(q0 - o)) > 1e-6 for o in out):
        out.append(np.asarray(q0, dtype=float))
    return out


def _best_failure(failures: Sequence[Unreachable]) -> Unreachable:
    """The most informative failure: the one that got the door furthest."""
    return max(failures, key=lambda e: e.reached)


# ---------------------------------------------------------------------------------------------- approach pose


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
                sweep[i] = _clear_sweep(pose, hinge, top, scene, free, start)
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
    best = str(_best_failure(failures)) if failures else "none within reach of the handle and clear of the door's sweep"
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
