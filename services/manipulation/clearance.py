"""Clearance checks on sampled points: arm and base against walls, furniture and door leaves; turns in place."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from functools import cache

import numpy as np

from services.manipulation.handle_grasps import GRASP_OPENING, OPEN_OPENING
from services.manipulation.ik import BasePose, arm_ik
from world.robot import ARM_LINKS, ARM_TUCK, RobotParams, T_world_base, rot_z, trans
from world.scene import DoorHinge, Scene, door_hinge, door_pose, room_solids

FreeFn = Callable[[float, float], bool]
ARM_CLEARANCE = 0.015  # m between the arm's link cylinders and the door leaf or furniture, holding the door
FREE_CLEARANCE = 0.03  # m, the same off the handle, where the arm moves faster and lags its setpoints more
BASE_CLEARANCE = 0.05  # m between the base footprint and the door's sweep or furniture
TURN_SAMPLES = 24  # headings at which a turn in place is checked
TURN_CLEARANCE = 0.02  # m the tucked arm keeps from furniture while the base turns in place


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


def clear_sweep(base_pose: BasePose, hinge: DoorHinge, top: float, scene: Scene | None,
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
