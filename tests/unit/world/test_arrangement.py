"""Arrangements: seeded sampling from habits, placement constraints, solids and serialisation."""

from __future__ import annotations

import functools
import json
import math

import numpy as np
import pytest

from world.arrangement import (
    Arrangement,
    ArrangementError,
    arrangement_from_dict,
    arrangement_solids,
    arrangement_to_dict,
    instance_counts,
    objects_in,
    sample_arrangement,
)
from world.kitchen import generate_kitchen
from world.objects import OBJECT_SHAPES
from world.scene import Scene
from world.vocabulary import OBJECT_CLASSES, class_id, decode_label


@functools.cache
def kitchen(seed: int) -> Scene:
    """The generated kitchen of a seed (cached across tests)."""
    return generate_kitchen(seed, f"k{seed}")


def _footprint_points(o, step: float = 0.004) -> np.ndarray:
    """World points (N x 2) filling an object's footprint."""
    shape = OBJECT_SHAPES[o.cls]
    hx, hy = shape.half_xy
    u, v = np.meshgrid(np.arange(-hx, hx + 1e-9, step), np.arange(-hy, hy + 1e-9, step), indexing="ij")
    u, v = u.ravel(), v.ravel()
    if shape.round:
        keep = np.hypot(u, v) <= hx
        u, v = u[keep], v[keep]
    c, s = math.cos(o.yaw), math.sin(o.yaw)
    return np.stack([o.x + c * u - s * v, o.y + s * u + c * v], axis=1)


def _in_footprint(points: np.ndarray, o) -> np.ndarray:
    """Which points lie strictly inside an object's footprint."""
    shape = OBJECT_SHAPES[o.cls]
    c, s = math.cos(o.yaw), math.sin(o.yaw)
    d = points - (o.x, o.y)
    u, v = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
    if shape.round:
        return np.hypot(u, v) < shape.size[0]
    return (np.abs(u) < shape.size[0] / 2) & (np.abs(v) < shape.size[1] / 2)


def test_deterministic_and_varied() -> None:
    scene = kitchen(0)
    assert sample_arrangement(scene, 3) == sample_arrangement(scene, 3)
    assert sample_arrangement(scene, 3) != sample_arrangement(scene, 4)


@pytest.mark.parametrize("seed", range(10))
def test_counts_and_placement(seed: int) -> None:
    scene = kitchen(seed % 5)
    arr = sample_arrangement(scene, seed)
    counts = instance_counts(arr)
    assert set(counts) == set(OBJECT_CLASSES)
    assert all(0 <= n <= 3 for n in counts.values())
    for o in arr.objects:
        rec = scene.receptacle(o.receptacle)
        assert o.receptacle_kind == rec.kind
        assert scene.habits[o.cls].get(o.receptacle, 0) > 0
        assert o.z == pytest.approx(rec.bottom)
        assert OBJECT_SHAPES[o.cls].height <= rec.size[2]
        pts = _footprint_points(o)
        c, s = math.cos(rec.yaw), math.sin(rec.yaw)
        d = pts - rec.center[:2]
        u, v = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
        assert np.all(np.abs(u) <= rec.size[0] / 2 + 1e-9) and np.all(np.abs(v) <= rec.size[1] / 2 + 1e-9)
    for i, a in enumerate(arr.objects):
        pts = _footprint_points(a)
        for b in arr.objects[i + 1:]:
            if a.receptacle == b.receptacle:
                assert not _in_footprint(pts, b).any(), f"{a.name} overlaps {b.name}"


def test_counts_vary_over_seeds() -> None:
    seen = {n for seed in range(30) for n in instance_counts(sample_arrangement(kitchen(0), seed)).values()}
    assert seen == {0, 1, 2, 3}


def test_given_counts_and_habits() -> None:
    scene = kitchen(2)
    arr = sample_arrangement(scene, 0, counts={"apple": 5, "egg": 0})
    counts = instance_counts(arr)
    assert counts["apple"] == 5 and counts["egg"] == 0
    table = next(r.name for r in scene.receptacles if r.kind == "table top")
    habits = {cls: {table: 1.0} for cls in OBJECT_CLASSES}
    arr = sample_arrangement(scene, 1, habits=habits, counts=dict.fromkeys(OBJECT_CLASSES, 1))
    assert len(objects_in(arr, "table top")) == len(OBJECT_CLASSES)
    assert objects_in(arr, "sink") == []


def test_full_receptacles_fall_back_then_fail() -> None:
    scene = kitchen(0)
    fridge = next(r.name for r in scene.receptacles if r.kind == "fridge")
    table = next(r.name for r in scene.receptacles if r.kind == "table top")
    habits = {**scene.habits, "lettuce": {fridge: 0.99, table: 0.01}}
    arr = sample_arrangement(scene, 0, habits=habits, counts={"lettuce": 10})
    assert {o.receptacle for o in arr.objects if o.cls == "lettuce"} == {fridge, table}
    with pytest.raises(ArrangementError, match="cannot place lettuce_"):
        sample_arrangement(scene, 0, habits=habits, counts={"lettuce": 200})
    with pytest.raises(ArrangementError, match="unknown receptacles"):
        sample_arrangement(scene, 0, habits={**scene.habits, "egg": {"oven": 1.0}}, counts={"egg": 1})


def test_solids() -> None:
    arr = sample_arrangement(kitchen(1), 7, counts=dict.fromkeys(OBJECT_CLASSES, 2))
    solids = arrangement_solids(arr)
    assert len(solids) == len(arr.objects) == 2 * len(OBJECT_CLASSES)
    for s, o in zip(solids, arr.objects, strict=True):
        shape = OBJECT_SHAPES[o.cls]
        assert s.name == f"{o.cls}_{o.instance}"
        assert decode_label(s.label) == (class_id(o.cls), o.instance + 1)
        assert s.kind == shape.kind and s.size == shape.size and s.color == shape.color
        assert s.pose[2, 3] == pytest.approx(o.z + shape.height / 2)
        assert s.pose[:2, 3] == pytest.approx([o.x, o.y])


def test_dict_round_trip_and_errors() -> None:
    arr = sample_arrangement(kitchen(0), 11)
    d = json.loads(json.dumps(arrangement_to_dict(arr)))
    assert arrangement_from_dict(d) == arr
    assert isinstance(arrangement_from_dict(d), Arrangement)
    bad = json.loads(json.dumps(d))
    bad["objects"][0]["cls"] = "banana"
    with pytest.raises(ArrangementError, match=r"objects\[0\]\.cls: unknown object class 'banana'"):
        arrangement_from_dict(bad)
    bad = json.loads(json.dumps(d))
    del bad["objects"][0]["x"]
    with pytest.raises(ArrangementError, match=r"objects\[0\]\.x: Field required"):
        arrangement_from_dict(bad)
    bad = json.loads(json.dumps(d))
    bad["objects"].append(dict(bad["objects"][0]))
    with pytest.raises(ArrangementError, match="duplicate instance"):
        arrangement_from_dict(bad)
    with pytest.raises(ArrangementError, match="format"):
        arrangement_from_dict({**d, "format": "x"})
