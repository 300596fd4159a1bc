"""Scene files: the data model of a home (room, furniture, openable containers, receptacles, habits).

Frames: the room's floor is z = 0 and its free interior spans x in [0, size_x], y in [0, size_y]; walls
stand outside that rectangle. Every furniture, container and receptacle has a center, full extents
along its local axes, and a yaw about +z. A container's front (its door side) faces its local +x;
"left" and "right" are seen from the front, looking at the container (left is local -y).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from world.geometry import Solid, pose_xyz_yaw
from world.objects import OBJECT_SHAPES, fits_region
from world.versioned import dump_versioned, parse_versioned, read_document
from world.vocabulary import OBJECT_CLASSES, class_id, encode_label, receptacle_class

DEFAULT_SCENE = Path(__file__).resolve().parent / "scenes" / "default.yaml"  # the default home
SCENE_FORMAT = "memorial-iqa/scene"
SCENE_VERSION = 1
HABIT_TOLERANCE = 1e-6
ROOM_TOLERANCE = 1e-4

FLOOR_THICKNESS = 0.05
HANDLE_SIZE = (0.02, 0.03, 0.15)  # along the door's width, its normal, and the hinge axis
HANDLE_GAP = 0.04  # free space between the door's outer face and the bar
HANDLE_EDGE_INSET = 0.05  # from the container's side at the door's free edge to the bar's center
DOOR_REVEAL = 0.004  # gap at a door's free edge: flush neighbours' closed leaves must not touch (see door_hinge)

Vec3 = tuple[float, float, float]
FurnitureKind = Literal["counter", "table", "sink", "stove", "garbage_can", "shelf"]
ContainerKind = Literal["fridge", "microwave", "cabinet"]


class SceneError(ValueError):
    """A scene file or scene dictionary that cannot be used, with the offending field in the message."""


def _positive_extents(v: Vec3) -> Vec3:
    bad = [x for x in v if not x > 0]
    if bad:
        raise ValueError(f"each extent must be > 0 (got {bad[0]:g})")
    return v


def _unit_color(v: Vec3) -> Vec3:
    bad = [x for x in v if not 0.0 <= x <= 1.0]
    if bad:
        raise ValueError(f"each color component must be in 0..1 (got {bad[0]:g})")
    return v


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class Room(_Model):
    """The room's free interior size, wall height and wall thickness (walls stand outside the interior)."""

    size_x: float = Field(gt=0)
    size_y: float = Field(gt=0)
    wall_height: float = Field(gt=0)
    wall_thickness: float = Field(gt=0)


class Pose2D(_Model):
    """A planar pose on the floor."""

    x: float
    y: float
    yaw: float = 0.0


class _Box(_Model):
    """A named box with a center, full extents along its local axes and a yaw."""

    name: str = Field(min_length=1)
    center: Vec3
    size: Vec3
    yaw: float = 0.0

    _check_size = field_validator("size")(_positive_extents)

    def corners_xy(self) -> np.ndarray:
        """The four footprint corners in the world (4 x 2)."""
        return box_corners_xy(self.center, self.size, self.yaw)

    def z_range(self) -> tuple[float, float]:
        """Bottom and top height."""
        return self.center[2] - self.size[2] / 2.0, self.center[2] + self.size[2] / 2.0


class Furniture(_Box):
    """A solid box of furniture; `receptacle_class` is the label its camera pixels carry, if any."""

    kind: FurnitureKind
    color: Vec3 = (0.7, 0.7, 0.7)
    receptacle_class: str | None = None

    _check_color = field_validator("color")(_unit_color)

    @field_validator("receptacle_class")
    @classmethod
    def _known_receptacle(cls, v: str | None) -> str | None:
        return v if v is None else receptacle_class(v)


class Door(_Model):
    """A container's door: the hinge side seen from the front, the opening limit and the handle height."""

    hinge: Literal["left", "right"]
    max_angle: float = Field(gt=0, le=math.pi)
    handle_z: float = 0.0  # handle center height relative to the door's center


class Container(_Box):
    """An openable box: 5 panels (back, left, right, top, bottom), optional shelves, and a front door."""

    kind: ContainerKind
    wall: float = Field(gt=0)
    color: Vec3 = (0.9, 0.9, 0.9)
    door: Door
    shelves: tuple[float, ...] = ()  # heights of shelf top surfaces above the body's bottom

    _check_color = field_validator("color")(_unit_color)

    @model_validator(mode="after")
    def _check_walls(self) -> Container:
        if 2.0 * self.wall >= min(self.size):
            raise ValueError(f"wall thickness {self.wall:g} leaves no interior in size {list(self.size)}")
        lo, hi = 2.0 * self.wall, self.size[2] - self.wall
        for h in self.shelves:
            if not lo <= h <= hi:
                raise ValueError(f"shelf height {h:g} outside the interior ({lo:g}..{hi:g})")
        if abs(self.door.handle_z) + HANDLE_SIZE[2] / 2.0 > self.size[2] / 2.0:
            raise ValueError(f"door.handle_z {self.door.handle_z:g} puts the handle off the door")
        return self

    def interior(self) -> tuple[Vec3, Vec3]:
        """Center (container frame) and extents of the free inner volume with the door closed."""
        sx, sy, sz = self.size
        t = self.wall
        return (0.0, 0.0, 0.0), (sx - 2 * t, sy - 2 * t, sz - 2 * t)


class Receptacle(_Box):
    """A region where object bottoms may be placed: its bottom face is the support surface."""

    kind: str
    container: str | None = None

    @field_validator("kind")
    @classmethod
    def _known_kind(cls, v: str) -> str:
        return receptacle_class(v)

    @property
    def bottom(self) -> float:
        """Height of the support surface."""
        return self.center[2] - self.size[2] / 2.0

    def front_xy(self) -> tuple[float, float]:
        """Middle of the region's front edge (its local +x side) on the floor plane."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        h = self.size[0] / 2.0
        return self.center[0] + c * h, self.center[1] + s * h


Habits = dict[str, dict[str, float]]


class Scene(_Model):
    """A home: room, dock, furniture, containers, receptacles and habits."""

    name: str = Field(min_length=1)
    seed: int = 0
    room: Room
    dock: Pose2D
    furniture: tuple[Furniture, ...] = ()
    containers: tuple[Container, ...] = ()
    receptacles: tuple[Receptacle, ...]
    habits: Habits

    @model_validator(mode="after")
    def _check_consistency(self) -> Scene:
        problems = [*_name_problems(self), *_room_problems(self), *_container_problems(self)]
        problems += _habit_problems(self)
        if problems:
            raise ValueError("\n".join(problems))
        return self

    def receptacle(self, name: str) -> Receptacle:
        """The receptacle of a given name."""
        for r in self.receptacles:
            if r.name == name:
                return r
        raise KeyError(f"scene {self.name!r} has no receptacle {name!r}")

    def container(self, name: str) -> Container:
        """The container of a given name."""
        for c in self.containers:
            if c.name == name:
                return c
        raise KeyError(f"scene {self.name!r} has no container {name!r}")


def box_corners_xy(center: Iterable[float], size: Iterable[float], yaw: float) -> np.ndarray:
    """Footprint corners (4 x 2, counter-clockwise) of a yawed box."""
    cx, cy, _ = center
    sx, sy, _ = size
    local = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float) * (sx / 2.0, sy / 2.0)
    c, s = math.cos(yaw), math.sin(yaw)
    return local @ np.array([[c, s], [-s, c]]) + (cx, cy)


def _duplicates(names: Iterable[str]) -> list[str]:
    seen: set[str] = set()
    dup = []
    for n in names:
        if n in seen:
            dup.append(n)
        seen.add(n)
    return dup


def _name_problems(scene: Scene) -> list[str]:
    bodies = [f.name for f in scene.furniture] + [c.name for c in scene.containers]
    out = [f"furniture/containers: duplicate name {n!r}" for n in _duplicates(bodies)]
    out += [f"receptacles: duplicate name {n!r}" for n in _duplicates(r.name for r in scene.receptacles)]
    return out


def _inside_room(room: Room, pts: np.ndarray) -> bool:
    tol = ROOM_TOLERANCE
    return bool(
        np.all(pts[:, 0] >= -tol) and np.all(pts[:, 0] <= room.size_x + tol)
        and np.all(pts[:, 1] >= -tol) and np.all(pts[:, 1] <= room.size_y + tol)
    )


def _room_problems(scene: Scene) -> list[str]:
    room = scene.room
    out = []
    groups: list[tuple[str, tuple[_Box, ...]]] = [
        ("furniture", scene.furniture), ("containers", scene.containers), ("receptacles", scene.receptacles),
    ]
    for field, items in groups:
        for i, b in enumerate(items):
            lo, hi = b.z_range()
            if not _inside_room(room, b.corners_xy()) or lo < -ROOM_TOLERANCE or hi > room.wall_height:
                out.append(f"{field}[{i}] ({b.name}): region outside the room")
    if not _inside_room(room, np.array([[scene.dock.x, scene.dock.y]])):
        out.append(f"dock: ({scene.dock.x:g}, {scene.dock.y:g}) outside the room")
    return out


def _container_problems(scene: Scene) -> list[str]:
    names = {c.name for c in scene.containers}
    return [
        f"receptacles[{i}].container: unknown container {r.container!r}"
        for i, r in enumerate(scene.receptacles)
        if r.container is not None and r.container not in names
    ]


def _habit_problems(scene: Scene) -> list[str]:
    recs = {r.name: r for r in scene.receptacles}
    out = [f"habits.{c}: unknown object class; known: {', '.join(OBJECT_CLASSES)}"
           for c in scene.habits if c not in OBJECT_CLASSES]
    missing = [c for c in OBJECT_CLASSES if c not in scene.habits]
    if missing:
        out.append(f"habits: missing object classes {', '.join(missing)}")
    for cls, dist in scene.habits.items():
        out += _distribution_problems(f"habits.{cls}", dist, recs)
        if cls in OBJECT_SHAPES:
            out += [f"habits.{cls}.{r}: a {cls} does not fit receptacle region {list(recs[r].size)}"
                    for r, p in dist.items() if p > 0 and r in recs and not fits_region(cls, recs[r].size)]
    return out


def _distribution_problems(where: str, dist: Mapping[str, float],
                           recs: Mapping[str, Receptacle]) -> list[str]:
    out = [f"{where}.{r}: unknown receptacle" for r in dist if r not in recs]
    out += [f"{where}.{r}: probability must be >= 0 (got {p:g})" for r, p in dist.items() if p < 0]
    total = sum(dist.values())
    if abs(total - 1.0) > HABIT_TOLERANCE:
        out.append(f"{where}: probabilities sum to {total:.9g}, not 1")
    return out


def scene_from_dict(d: Any, source: str = "<dict>") -> Scene:
    """Validate a scene dictionary (as read from a file) into a Scene, raising SceneError."""
    return parse_versioned(d, Scene, SCENE_FORMAT, SCENE_VERSION, f"scene file {source}", SceneError)


def scene_to_dict(scene: Scene) -> dict[str, Any]:
    """The plain (YAML/JSON-able) dictionary of a scene, including format and version."""
    return dump_versioned(scene, SCENE_FORMAT, SCENE_VERSION)


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene file, raising SceneError."""
    data = read_document(path, "scene file", SceneError, yaml.safe_load, yaml.YAMLError, "YAML")
    return scene_from_dict(data, source=str(path))


def scene_yaml(scene: Scene) -> str:
    """The YAML text of a scene file."""
    return yaml.safe_dump(scene_to_dict(scene), sort_keys=False, default_flow_style=None, width=110)


def save_scene(scene: Scene, path: str | Path) -> None:
    """Write a scene file."""
    Path(path).write_text(scene_yaml(scene))


# ---------------------------------------------------------------------------------------------- geometry


@dataclass(frozen=True)
class DoorHinge:
    """A container door as a revolute joint: a positive rotation about the hinge frame's z opens it."""

    container: str
    T_world_hinge: np.ndarray
    T_hinge_leaf: np.ndarray
    leaf_size: Vec3
    T_hinge_handle: np.ndarray
    handle_size: Vec3
    max_angle: float
    label: int


def _rot_z(angle: float) -> np.ndarray:
    return pose_xyz_yaw(0.0, 0.0, 0.0, angle)


def _translation(x: float, y: float, z: float) -> np.ndarray:
    return pose_xyz_yaw(x, y, z, 0.0)


def container_pose(c: Container) -> np.ndarray:
    """World pose of a container's body frame (its center)."""
    return pose_xyz_yaw(*c.center, c.yaw)


def container_label(c: Container) -> int:
    """Camera label of a container's body and door."""
    return encode_label(class_id(c.kind), 0)


def door_hinge(c: Container) -> DoorHinge:
    """The hinge of a container's door; its frame's x runs along the closed leaf, y points outward."""
    sx, sy, sz = c.size
    t = c.wall
    sign = -1.0 if c.door.hinge == "left" else 1.0  # hinge on local -y (left) or +y (right)
    T = np.eye(4)
    T[:3, 0] = (0.0, -sign, 0.0)  # from the hinge across the opening
    T[:3, 1] = (1.0, 0.0, 0.0)  # outward, away from the interior
    T[:3, 2] = (0.0, 0.0, sign)
    T[:3, 3] = (sx / 2.0, sign * sy / 2.0, 0.0)
    # Opening, the back corner of the free edge first swings ~t²/4w further across: where two free edges
    # meet (a double door), leaves the full width would lock each other shut. Real doors have this reveal.
    w = sy - DOOR_REVEAL
    gx, gy, gz = HANDLE_SIZE
    return DoorHinge(
        container=c.name,
        T_world_hinge=container_pose(c) @ T,
        T_hinge_leaf=_translation(w / 2.0, -t / 2.0, 0.0),
        leaf_size=(w, t, sz),
        T_hinge_handle=_translation(sy - HANDLE_EDGE_INSET, HANDLE_GAP + gy / 2.0, sign * c.door.handle_z),
        handle_size=(gx, gy, gz),
        max_angle=c.door.max_angle,
        label=container_label(c),
    )


def door_pose(hinge: DoorHinge, angle: float) -> tuple[np.ndarray, np.ndarray]:
    """World poses (leaf, handle) of a door opened by `angle` rad (0 closed, positive opens)."""
    T = hinge.T_world_hinge @ _rot_z(angle)
    return T @ hinge.T_hinge_leaf, T @ hinge.T_hinge_handle


def _panel_boxes(c: Container) -> list[tuple[str, Vec3, Vec3]]:
    """Name, center (container frame) and size of each body panel."""
    sx, sy, sz = c.size
    t = c.wall
    d = sx - 2 * t  # depth between the back panel and the door
    panels: list[tuple[str, Vec3, Vec3]] = [
        ("back", (-sx / 2 + t / 2, 0.0, 0.0), (t, sy, sz)),
        ("left", (0.0, -sy / 2 + t / 2, 0.0), (d, t, sz)),
        ("right", (0.0, sy / 2 - t / 2, 0.0), (d, t, sz)),
        ("top", (0.0, 0.0, sz / 2 - t / 2), (d, sy - 2 * t, t)),
        ("bottom", (0.0, 0.0, -sz / 2 + t / 2), (d, sy - 2 * t, t)),
    ]
    panels += [(f"shelf_{i}", (0.0, 0.0, -sz / 2 + h - t / 2), (d, sy - 2 * t, t))
               for i, h in enumerate(c.shelves)]
    return panels


def container_solids(c: Container, angle: float = 0.0) -> list[Solid]:
    """Body panels, door leaf and handle of one container with its door at `angle`."""
    T = container_pose(c)
    label = container_label(c)
    out = [Solid(f"{c.name}/{n}", "box", size, T @ _translation(*ctr), c.color, label)
           for n, ctr, size in _panel_boxes(c)]
    hinge = door_hinge(c)
    T_leaf, T_handle = door_pose(hinge, angle)
    out.append(Solid(f"{c.name}/door", "box", hinge.leaf_size, T_leaf, c.color, label))
    out.append(Solid(f"{c.name}/handle", "box", hinge.handle_size, T_handle, (0.25, 0.25, 0.27), label))
    return out


def room_solids(room: Room) -> list[Solid]:
    """Floor (top face at z = 0) and the four walls around the room's interior."""
    X, Y, H, t = room.size_x, room.size_y, room.wall_height, room.wall_thickness
    floor_c, wall_c = (0.55, 0.5, 0.45), (0.85, 0.85, 0.82)
    return [
        Solid("floor", "box", (X + 2 * t, Y + 2 * t, FLOOR_THICKNESS),
              _translation(X / 2, Y / 2, -FLOOR_THICKNESS / 2), floor_c),
        Solid("wall_south", "box", (X + 2 * t, t, H), _translation(X / 2, -t / 2, H / 2), wall_c),
        Solid("wall_north", "box", (X + 2 * t, t, H), _translation(X / 2, Y + t / 2, H / 2), wall_c),
        Solid("wall_west", "box", (t, Y, H), _translation(-t / 2, Y / 2, H / 2), wall_c),
        Solid("wall_east", "box", (t, Y, H), _translation(X + t / 2, Y / 2, H / 2), wall_c),
    ]


def furniture_solid(f: Furniture) -> Solid:
    """The box of one piece of furniture."""
    label = encode_label(class_id(f.receptacle_class), 0) if f.receptacle_class else 0
    return Solid(f.name, "box", f.size, pose_xyz_yaw(*f.center, f.yaw), f.color, label)


def scene_solids(scene: Scene, door_angles: Mapping[str, float] | None = None) -> list[Solid]:
    """All static solids of a scene (room, furniture, containers) with doors at the given angles (rad)."""
    angles = dict(door_angles or {})
    names = {c.name: c for c in scene.containers}
    for n, a in angles.items():
        if n not in names:
            raise ValueError(f"door angle for unknown container {n!r}")
        if not -1e-9 <= a <= names[n].door.max_angle + 1e-9:
            raise ValueError(f"door angle {a:g} of {n!r} outside 0..{names[n].door.max_angle:g}")
    out = room_solids(scene.room) + [furniture_solid(f) for f in scene.furniture]
    for c in scene.containers:
        out += container_solids(c, angles.get(c.name, 0.0))
    return out
