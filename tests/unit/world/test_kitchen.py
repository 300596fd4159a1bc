"""Procedural kitchens: determinism, layout constraints, door swings and habits."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from scipy import ndimage

from world.kitchen import generate_kitchen
from world.objects import fits_region
from world.robot import ROBOT_RADIUS
from world.scene import DEFAULT_SCENE, Scene, door_hinge, door_pose, load_scene
from world.vocabulary import OBJECT_CLASSES, RECEPTACLE_CLASSES

SEEDS = range(20)


@functools.cache
def kitchen(seed: int) -> Scene:
    """The generated kitchen of a seed (cached across tests)."""
    return generate_kitchen(seed, f"k{seed}")


def _to_local(points: np.ndarray, center, yaw: float) -> np.ndarray:
    """Points (N x 2) in the frame of a yawed box centered at `center`."""
    c, s = math.cos(yaw), math.sin(yaw)
    d = points - np.asarray(center[:2])
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)


def _footprint_distance(points: np.ndarray, body) -> np.ndarray:
    """Planar distance of points to a body's footprint (0 inside)."""
    loc = np.abs(_to_local(points, body.center, body.yaw)) - np.array(body.size[:2]) / 2
    return np.hypot(np.maximum(loc[:, 0], 0), np.maximum(loc[:, 1], 0))


def _box_points(center, size, yaw: float, step: float = 0.02, shrink: float = 0.01) -> np.ndarray:
    """A grid of points (N x 3) filling a yawed box shrunk by `shrink` on every side."""
    axes = [np.linspace(-(s / 2 - shrink), s / 2 - shrink, max(2, int(s / step) + 1)) for s in size]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    c, s = math.cos(yaw), math.sin(yaw)
    return np.stack([center[0] + c * g[:, 0] - s * g[:, 1], center[1] + s * g[:, 0] + c * g[:, 1],
                     center[2] + g[:, 2]], axis=1)


def _inside(points: np.ndarray, body) -> np.ndarray:
    """Which points lie strictly inside a body's box."""
    loc = np.abs(_to_local(points[:, :2], body.center, body.yaw)) < np.array(body.size[:2]) / 2
    z = np.abs(points[:, 2] - body.center[2]) < body.size[2] / 2
    return loc.all(axis=1) & z


def _bodies(scene: Scene) -> list:
    return [*scene.furniture, *scene.containers]


def test_default_scene_file_matches_generator() -> None:
    assert load_scene(DEFAULT_SCENE) == generate_kitchen(seed=0, name="default")


def test_deterministic_and_varied() -> None:
    assert generate_kitchen(5, "a") == generate_kitchen(5, "a")
    layouts = {tuple((f.name, f.center) for f in kitchen(s).furniture) for s in range(6)}
    assert len(layouts) == 6


@pytest.mark.parametrize("seed", SEEDS)
def test_room_and_receptacles(seed: int) -> None:
    scene = kitchen(seed)
    assert 4.5 <= scene.room.size_x <= 6.0 and 4.0 <= scene.room.size_y <= 5.5
    assert scene.room.wall_height == pytest.approx(2.4)
    assert {r.kind for r in scene.receptacles} == set(RECEPTACLE_CLASSES)
    kinds = [c.kind for c in scene.containers]
    assert kinds.count("fridge") == 1 and kinds.count("microwave") == 1 and 1 <= kinds.count("cabinet") <= 3


@pytest.mark.parametrize("seed", SEEDS)
def test_bodies_inside_room_and_disjoint(seed: int) -> None:
    scene = kitchen(seed)
    bodies = _bodies(scene)
    for b in bodies:
        pts = _box_points(b.center, b.size, b.yaw, step=0.05, shrink=0.0)
        assert pts[:, 0].min() >= -1e-6 and pts[:, 0].max() <= scene.room.size_x + 1e-6, b.name
        assert pts[:, 1].min() >= -1e-6 and pts[:, 1].max() <= scene.room.size_y + 1e-6, b.name
    for i, a in enumerate(bodies):
        pts = _box_points(a.center, a.size, a.yaw)
        for b in bodies[i + 1:]:
            assert not _inside(pts, b).any(), f"{a.name} overlaps {b.name}"


@pytest.mark.parametrize("seed", SEEDS)
def test_dock_is_free(seed: int) -> None:
    scene = kitchen(seed)
    dock = np.array([[scene.dock.x, scene.dock.y]])
    for b in _bodies(scene):
        assert _footprint_distance(dock, b)[0] >= 0.5, b.name


@pytest.mark.parametrize("seed", SEEDS)
def test_receptacle_fronts_reachable(seed: int) -> None:
    scene = kitchen(seed)
    cell = 0.05
    nx, ny = int(scene.room.size_x / cell), int(scene.room.size_y / cell)
    X, Y = np.meshgrid((np.arange(nx) + 0.5) * cell, (np.arange(ny) + 0.5) * cell, indexing="ij")
    pts = np.stack([X.ravel(), Y.ravel()], axis=1)
    free = ((pts[:, 0] > ROBOT_RADIUS) & (pts[:, 0] < scene.room.size_x - ROBOT_RADIUS)
            & (pts[:, 1] > ROBOT_RADIUS) & (pts[:, 1] < scene.room.size_y - ROBOT_RADIUS))
    for b in _bodies(scene):
        free &= _footprint_distance(pts, b) > ROBOT_RADIUS
    labels, _ = ndimage.label(free.reshape(nx, ny))
    dock_label = labels[int(scene.dock.x / cell), int(scene.dock.y / cell)]
    assert dock_label > 0
    reach = pts[(labels == dock_label).ravel()]
    for r in scene.receptacles:
        fx, fy = r.front_xy()
        assert np.hypot(reach[:, 0] - fx, reach[:, 1] - fy).min() <= 0.8, r.name


@pytest.mark.parametrize("seed", SEEDS)
def test_doors_swing_to_90_degrees(seed: int) -> None:
    scene = kitchen(seed)
    for c in scene.containers:
        h = door_hinge(c)
        assert h.max_angle >= math.pi / 2
        others = [b for b in _bodies(scene) if b.name != c.name]
        for angle in np.linspace(0.0, math.pi / 2, 7):
            for T, size in zip(door_pose(h, float(angle)), (h.leaf_size, h.handle_size), strict=True):
                yaw = math.atan2(T[1, 0], T[0, 0])
                pts = _box_points(T[:3, 3], size, yaw, step=0.02, shrink=0.002)
                assert pts[:, :2].min() >= 0 and pts[:, 0].max() <= scene.room.size_x
                assert pts[:, 1].max() <= scene.room.size_y
                for b in others:
                    assert not _inside(pts, b).any(), f"{c.name} door at {angle:.2f} hits {b.name}"


def test_receptacle_regions_inside_containers() -> None:
    for seed in SEEDS:
        scene = kitchen(seed)
        for r in scene.receptacles:
            if r.container:
                pts = _box_points(r.center, r.size, r.yaw, step=0.1, shrink=0.0)
                assert _inside(pts, scene.container(r.container)).all(), r.name


@pytest.mark.parametrize("seed", SEEDS)
def test_habits_peaked_and_fitting(seed: int) -> None:
    scene = kitchen(seed)
    assert set(scene.habits) == set(OBJECT_CLASSES)
    for cls, dist in scene.habits.items():
        assert sum(dist.values()) == pytest.approx(1.0, abs=1e-6)
        assert 0.55 <= max(dist.values()) <= 0.9, cls
        assert len(dist) >= 2, cls
        for name, p in dist.items():
            rec = scene.receptacle(name)
            assert fits_region(cls, rec.size), (cls, name)
            if rec.kind == "garbage can":
                assert p <= 0.05 + 1e-9


@pytest.mark.parametrize("seed", SEEDS)
def test_every_door_swings_open_in_the_physics(seed: int) -> None:
    """Pushed at its hinge, each closed door opens wide in DART (flush neighbours' leaves must not lock it)."""
    from services.sim_bridge.world import build_world

    world = build_world(kitchen(seed), None, 0.01)
    world.robot.set_base_pose(-20.0, -20.0, 0.0)  # out of every door's way (the dock may stand in a swing)
    for name, joint in world.door_joints.items():
        for _ in range(60):
            joint.setForce(0, 5.0)
            world.world.step()
        assert world.door_angles()[name] > 1.0, f"{name} of kitchen {seed} stuck at {world.door_angles()[name]:.3f}"
