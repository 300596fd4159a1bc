"""Arrangements: which objects lie where in a home for one task, sampled from the home's habits."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from world.boxes import boxes_overlap, point_box_distance
from world.geometry import Solid, pose_xyz_yaw
from world.objects import FIT_MARGIN, OBJECT_SHAPES, ObjectShape
from world.scene import Receptacle, Scene
from world.versioned import dump_versioned, parse_versioned
from world.vocabulary import (
    LABEL_STRIDE,
    OBJECT_CLASSES,
    class_id,
    encode_label,
    object_class,
    receptacle_class,
)

ARRANGEMENT_FORMAT = "memorial-iqa/arrangement"
ARRANGEMENT_VERSION = 1
MAX_COUNT = 3
POSITION_TRIES = 200
OBJECT_GAP = 0.01  # minimum free space between two objects' footprints


class ArrangementError(ValueError):
    """An arrangement that cannot be sampled or a dictionary that is not a valid arrangement."""


class ObjectInstance(BaseModel):
    """One object: its class, instance number, receptacle, bottom-center position and yaw (world frame)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    cls: str
    instance: int = Field(ge=0, le=LABEL_STRIDE - 2)
    receptacle: str
    receptacle_kind: str
    x: float
    y: float
    z: float
    yaw: float = 0.0

    @field_validator("cls")
    @classmethod
    def _known_class(cls, v: str) -> str:
        return object_class(v)

    @field_validator("receptacle_kind")
    @classmethod
    def _known_kind(cls, v: str) -> str:
        return receptacle_class(v)

    @property
    def name(self) -> str:
        """Solid name `cls_instance`."""
        return f"{self.cls}_{self.instance}"

    @property
    def shape(self) -> ObjectShape:
        """The class's primitive shape."""
        return OBJECT_SHAPES[self.cls]


class Arrangement(BaseModel):
    """All objects of one task in one home."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    scene_name: str
    seed: int
    objects: tuple[ObjectInstance, ...] = ()

    @model_validator(mode="after")
    def _unique_instances(self) -> Arrangement:
        seen: set[tuple[str, int]] = set()
        for i, o in enumerate(self.objects):
            if (o.cls, o.instance) in seen:
                raise ValueError(f"objects[{i}]: duplicate instance {o.name}")
            seen.add((o.cls, o.instance))
        return self


# -------------------------------------------------------------------------------------- placement


def _overlaps(a: ObjectInstance, b: ObjectInstance, gap: float = OBJECT_GAP) -> bool:
    """Whether two objects' volumes come closer than `gap` (footprints and height ranges)."""
    sa, sb = a.shape, b.shape
    if a.z + sa.height <= b.z or b.z + sb.height <= a.z:
        return False
    if sa.round and sb.round:
        return math.hypot(a.x - b.x, a.y - b.y) < sa.size[0] + sb.size[0] + gap
    if sa.round or sb.round:
        circ, box = (a, b) if sa.round else (b, a)
        bs = box.shape
        dist = point_box_distance((circ.x, circ.y), (box.x, box.y, 0.0), (bs.size[0], bs.size[1], 1.0),
                                  box.yaw)
        return dist < circ.shape.size[0] + gap
    return boxes_overlap(((a.x, a.y, 0.0), (sa.size[0], sa.size[1], 1.0), a.yaw),
                         ((b.x, b.y, 0.0), (sb.size[0], sb.size[1], 1.0), b.yaw), tol=-gap)


def _fit_yaw(shape: ObjectShape, rel: float, ax: float, ay: float) -> float | None:
    """A yaw relative to the region near `rel` whose footprint bound fits half extents (ax, ay)."""
    for cand in (rel, 0.0, math.pi / 2):
        hx, hy = shape.half_extents_at(cand)
        if hx <= ax and hy <= ay:
            return cand
    return None


def _try_place(rng: np.random.Generator, cls: str, instance: int, rec: Receptacle,
               placed: list[ObjectInstance]) -> ObjectInstance | None:
    """Draw positions in a receptacle region until one is free, or give up after POSITION_TRIES."""
    shape = OBJECT_SHAPES[cls]
    if shape.height > rec.size[2]:
        return None
    ax, ay = rec.size[0] / 2 - FIT_MARGIN, rec.size[1] / 2 - FIT_MARGIN
    c, s = math.cos(rec.yaw), math.sin(rec.yaw)
    for _ in range(POSITION_TRIES):
        rel = _fit_yaw(shape, float(rng.uniform(-math.pi, math.pi)), ax, ay)
        if rel is None:
            return None
        hx, hy = shape.half_extents_at(rel)
        u, v = rng.uniform(-(ax - hx), ax - hx), rng.uniform(-(ay - hy), ay - hy)
        obj = ObjectInstance(
            cls=cls, instance=instance, receptacle=rec.name, receptacle_kind=rec.kind,
            x=rec.center[0] + c * u - s * v, y=rec.center[1] + s * u + c * v, z=rec.bottom,
            yaw=math.remainder(rec.yaw + rel, 2 * math.pi),
        )
        if not any(_overlaps(obj, p) for p in placed):
            return obj
    return None


def _class_weights(scene: Scene, habits: Mapping[str, Mapping[str, float]], cls: str) -> dict[str, float]:
    """Positive habit weights of one class, checked against the scene's receptacles."""
    dist = habits.get(cls)
    if dist is None:
        raise ArrangementError(f"habits: no distribution for class {cls!r}")
    names = {r.name for r in scene.receptacles}
    unknown = [r for r in dist if r not in names]
    if unknown:
        raise ArrangementError(f"habits.{cls}: unknown receptacles {unknown} in scene {scene.name!r}")
    weights = {r: float(p) for r, p in dist.items() if p > 0}
    if not weights:
        raise ArrangementError(f"habits.{cls}: no receptacle has positive probability")
    return weights


def _place_instance(rng: np.random.Generator, scene: Scene, cls: str, instance: int,
                    weights: dict[str, float], placed: list[ObjectInstance]) -> ObjectInstance:
    """Place one instance, drawing receptacles by habit and dropping those that are full."""
    left = dict(weights)
    while left:
        names = list(left)
        p = np.array([left[n] for n in names])
        name = names[int(rng.choice(len(names), p=p / p.sum()))]
        obj = _try_place(rng, cls, instance, scene.receptacle(name), placed)
        if obj is not None:
            return obj
        del left[name]
    raise ArrangementError(f"cannot place {cls}_{instance}: no free space in {sorted(weights)}")


def _footprint_area(shape: ObjectShape) -> float:
    """Area of an object's footprint."""
    hx, hy = shape.half_xy
    return math.pi * hx * hx if shape.round else 4.0 * hx * hy


def _draw_counts(rng: np.random.Generator, counts: Mapping[str, int] | None) -> dict[str, int]:
    """Uniform 0..MAX_COUNT per class, overridden by `counts` where given."""
    drawn = dict(zip(OBJECT_CLASSES, (int(n) for n in rng.integers(0, MAX_COUNT + 1, len(OBJECT_CLASSES))),
                     strict=True))
    for cls, n in (counts or {}).items():
        if cls not in OBJECT_SHAPES:
            raise ArrangementError(f"counts: unknown object class {cls!r}")
        if not 0 <= n < LABEL_STRIDE - 1:
            raise ArrangementError(f"counts.{cls}: must be in 0..{LABEL_STRIDE - 2} (got {n})")
        drawn[cls] = int(n)
    return drawn


def sample_arrangement(scene: Scene, seed: int, habits: Mapping[str, Mapping[str, float]] | None = None,
                       counts: Mapping[str, int] | None = None) -> Arrangement:
    """Objects drawn from habits: per class 0..3 instances (or `counts[cls]`), free positions in regions."""
    rng = np.random.default_rng(seed)
    habits = scene.habits if habits is None else habits
    n_of = _draw_counts(rng, counts)
    weights = {cls: _class_weights(scene, habits, cls) for cls in OBJECT_CLASSES if n_of[cls] > 0}
    # large footprints first: random sequential placement packs far better that way
    order = sorted(weights, key=lambda c: -_footprint_area(OBJECT_SHAPES[c]))
    placed: list[ObjectInstance] = []
    for cls in order:
        for i in range(n_of[cls]):
            placed.append(_place_instance(rng, scene, cls, i, weights[cls], placed))
    rank = {c: k for k, c in enumerate(OBJECT_CLASSES)}
    objects = sorted(placed, key=lambda o: (rank[o.cls], o.instance))
    return Arrangement(scene_name=scene.name, seed=seed, objects=tuple(objects))


# -------------------------------------------------------------------------------------- io and queries


def arrangement_to_dict(arr: Arrangement) -> dict[str, Any]:
    """The plain (JSON-able) dictionary of an arrangement, including format and version."""
    return dump_versioned(arr, ARRANGEMENT_FORMAT, ARRANGEMENT_VERSION)


def arrangement_from_dict(d: Any, source: str = "<dict>") -> Arrangement:
    """Validate an arrangement dictionary, raising ArrangementError naming the bad field."""
    return parse_versioned(d, Arrangement, ARRANGEMENT_FORMAT, ARRANGEMENT_VERSION, f"arrangement {source}",
                           ArrangementError, header_required=False)


def object_label(obj: ObjectInstance) -> int:
    """Camera label of an object (instance numbers in labels start at 1)."""
    return encode_label(class_id(obj.cls), obj.instance + 1)


def object_solid(obj: ObjectInstance) -> Solid:
    """The primitive solid of one object."""
    shape = obj.shape
    pose = pose_xyz_yaw(obj.x, obj.y, obj.z + shape.height / 2.0, obj.yaw)
    return Solid(obj.name, shape.kind, shape.size, pose, shape.color, object_label(obj))


def arrangement_solids(arr: Arrangement) -> list[Solid]:
    """The solids of all objects of an arrangement."""
    return [object_solid(o) for o in arr.objects]


def instance_counts(arr: Arrangement) -> dict[str, int]:
    """Number of instances of every object class (zeros included)."""
    out = dict.fromkeys(OBJECT_CLASSES, 0)
    for o in arr.objects:
        out[o.cls] += 1
    return out


def objects_in(arr: Arrangement, receptacle_kind: str) -> list[ObjectInstance]:
    """Objects lying in receptacles of one class (e.g. "fridge")."""
    receptacle_class(receptacle_kind)
    return [o for o in arr.objects if o.receptacle_kind == receptacle_kind]
