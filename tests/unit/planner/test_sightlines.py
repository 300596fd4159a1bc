"""Tests of the sight lines into open containers and of viewpoints that use them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from iqa.evaluation.dataset import generate_dataset, home_scene
from services.manipulation.clearance import turn_clear
from services.planner.layout import TUCKED_CAMERA, WIDE_OPENING, HomeLayout
from services.planner.sightlines import blockers, clear_of, interior_samples, leaf_corners, visible_share
from world.scene import DEFAULT_SCENE, Scene, load_scene

NARROW_FRIDGE_HOME = "home_027"


@pytest.fixture(scope="module")
def scene() -> Scene:
    """The default home."""
    return load_scene(DEFAULT_SCENE)


def front_camera(scene: Scene, name: str, distance: float, side: float) -> np.ndarray:
    """A camera place in front of a receptacle, `side` m to its left as seen from it."""
    rec = scene.receptacle(name)
    fx, fy = rec.front_xy()
    nx, ny = math.cos(rec.yaw), math.sin(rec.yaw)
    return np.array([fx + distance * nx - side * ny, fy + distance * ny + side * nx])


def test_a_wider_door_shows_more_of_the_fridge(scene: Scene) -> None:
    fridge = scene.container("fridge")
    rec = scene.receptacle("fridge")
    targets = interior_samples(rec)
    local = (targets - rec.center[:2]) @ np.array([[math.cos(rec.yaw), -math.sin(rec.yaw)],
                                                   [math.sin(rec.yaw), math.cos(rec.yaw)]])
    assert len(targets) == 16 and np.all(np.abs(local) < np.array(rec.size[:2]) / 2)  # inside the footprint
    camera = front_camera(scene, "fridge", 0.6, 0.0)
    shares = [visible_share(camera, targets, blockers(fridge, a)) for a in (0.0, 0.6, 0.9, 1.5)]
    assert shares[0] == 0.0  # the closed door hides everything
    assert shares[1] <= shares[2] <= shares[3] and shares[3] > shares[1]
    assert shares[3] >= 0.9


def test_the_body_hides_what_is_behind_its_sides(scene: Scene) -> None:
    fridge = scene.container("fridge")
    targets = interior_samples(scene.receptacle("fridge"))
    behind = np.array(fridge.center[:2]) - 2.0 * np.array([math.cos(fridge.yaw), math.sin(fridge.yaw)])
    assert visible_share(behind, targets, blockers(fridge, 1.9)) == 0.0


def test_clear_of_an_open_leaf(scene: Scene) -> None:
    leaf = leaf_corners(scene.container("microwave"), 1.2)
    center = leaf.mean(axis=0)
    assert not clear_of(leaf, tuple(center), 0.1)  # inside the leaf
    far = center + np.array([3.0, 0.0])
    assert clear_of(leaf, tuple(far), 0.5)


def test_open_container_viewpoints_see_inside_past_the_planned_opening(scene: Scene) -> None:
    layout = HomeLayout(scene)
    vp = layout.viewpoints["microwave"]
    angle = layout.opening("microwave")
    assert angle is not None and angle >= 1.2  # opened wide, not to the old 0.9
    container = scene.container("microwave")
    x, y, yaw = vp.pose
    turn = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    cam = np.array([x, y]) + turn @ TUCKED_CAMERA[:2]
    assert visible_share(cam, interior_samples(scene.receptacle("microwave")), blockers(container, angle)) >= 0.9
    assert clear_of(leaf_corners(container, angle), (x, y), layout.clearance - 0.05)
    assert turn_clear(x, y, scene, [("microwave", angle)])  # the tucked hand does not push the open door shut
    ax, ay, _ = layout.approach_pose("microwave")
    assert turn_clear(ax, ay, scene)  # the tucked arm turns there without touching the counter


def test_an_open_leaf_blocks_turning_near_it(scene: Scene) -> None:
    layout = HomeLayout(scene)
    leaf = leaf_corners(scene.container("microwave"), 1.5)
    near = [(float(x), float(y)) for x in np.arange(-0.8, 0.81, 0.1) + leaf[:, 0].mean()
            for y in np.arange(-0.8, 0.81, 0.1) + leaf[:, 1].mean() if layout.is_free(float(x), float(y))]
    closed = [turn_clear(x, y, scene) for x, y in near]
    opened = [turn_clear(x, y, scene, [("microwave", 1.5)]) for x, y in near]
    assert all(c for c, o in zip(closed, opened, strict=True) if o)  # an open door only adds to what is in the way
    assert any(c and not o for c, o in zip(closed, opened, strict=True))


def test_the_base_backs_off_straight_before_turning_with_a_door_open(scene: Scene) -> None:
    layout = HomeLayout(scene)
    for c in scene.containers:
        pose, angle = layout.approach_pose(c.name), layout.opening(c.name)
        if pose is None or angle is None:
            continue
        leave, leaves = layout.leave_pose(c.name), layout.open_leaves(c.name)
        assert (c.name, angle) in leaves  # the widest planned opening, a re-grasp's if it has one...
        assert min(a for _, a in leaves) <= angle  # ...and the first one, where a failed re-grasp leaves it
        if turn_clear(pose[0], pose[1], scene, leaves):
            assert leave is None
            continue
        assert leave is not None, c.name
        back = np.array(pose[:2]) - np.array(leave[:2])
        assert leave[2] == pose[2] and 0.0 < np.linalg.norm(back) <= 0.6
        assert np.dot(back, (math.cos(pose[2]), math.sin(pose[2]))) == pytest.approx(np.linalg.norm(back))
        assert layout.is_free(leave[0], leave[1]) and turn_clear(leave[0], leave[1], scene, leaves)


def test_turning_next_to_a_counter_is_not_clear(scene: Scene) -> None:
    layout = HomeLayout(scene)
    xs, ys = layout.spec.centers()
    free = [(float(x), float(y)) for x, y, ok in zip(xs.ravel()[::7], ys.ravel()[::7], layout.free.ravel()[::7],
                                                     strict=True) if ok]
    stuck = [p for p in free if not turn_clear(*p, scene)]
    assert stuck and len(stuck) < len(free)  # the base fits there, the tucked hand would touch furniture
    assert turn_clear(scene.dock.x, scene.dock.y, scene)


@pytest.fixture(scope="module")
def narrow_fridge_home() -> Scene:
    """A test home whose fridge opens to 0.9 rad from where its closed handle is in reach."""
    return home_scene(generate_dataset(0).home(NARROW_FRIDGE_HOME))


@pytest.mark.slow
def test_a_door_left_across_its_opening_is_opened_wider_from_a_second_pose(narrow_fridge_home: Scene) -> None:
    scene = narrow_fridge_home
    layout = HomeLayout(scene)
    narrow = [c.name for c in scene.containers if c.door is not None and layout.widen_pose(c.name) is not None]
    assert "fridge" in narrow
    for name in narrow:
        first = min(a for _, a in layout.open_leaves(name))
        wide = layout.opening(name)
        assert first < WIDE_OPENING <= wide
        pose = layout.widen_pose(name)
        assert pose != layout.approach_pose(name) and layout.is_free(pose[0], pose[1])
        container = scene.container(name)
        for _, a in layout.open_leaves(name):  # clear of the leaf wherever the door may be left
            assert clear_of(leaf_corners(container, a), pose[:2], layout.clearance - 0.05)
        vp = layout.viewpoints[name]
        x, y, yaw = vp.pose
        turn = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
        cam = np.array([x, y]) + turn @ TUCKED_CAMERA[:2]
        rec = scene.receptacle(name)
        seen = visible_share(cam, interior_samples(rec), blockers(container, wide))
        assert seen > visible_share(cam, interior_samples(rec), blockers(container, first))


@pytest.mark.slow
@pytest.mark.parametrize("home", ["default", NARROW_FRIDGE_HOME])
def test_approach_poses_keep_off_the_other_doors_leaves(scene: Scene, narrow_fridge_home: Scene, home: str) -> None:
    scene = scene if home == "default" else narrow_fridge_home
    layout = HomeLayout(scene)
    doors = [c for c in scene.containers if c.door is not None]
    for c in doors:
        for pose in (layout.approach_pose(c.name), layout.widen_pose(c.name)):
            if pose is None:
                continue
            for other in doors:
                if other.name == c.name:
                    continue
                for _, a in layout.open_leaves(other.name):
                    assert clear_of(leaf_corners(other, a), pose[:2], layout.clearance - 1e-6), (c.name, other.name, a)


@pytest.mark.slow
def test_viewpoints_have_a_fallback_off_the_other_doors_leaves() -> None:
    """home_028's cabinet_0 viewpoint stands in the swing of its fridge, left open once looked into: the robot
    then opened the cabinet and found no path to look in. A viewpoint in another door's swing now has a
    fallback that keeps the layout's clearance from the other doors' leaves at every angle they may be left at;
    one off them has none."""
    scene = home_scene(generate_dataset(0).home("home_028"))
    layout = HomeLayout(scene)
    doors = [c for c in scene.containers if c.door is not None]
    fallbacks = set()
    for name, vp in layout.viewpoints.items():
        others = [(o, a) for o in doors if o.name != vp.container for _, a in layout.open_leaves(o.name)]

        def clear(pose: tuple[float, float, float], others: list = others) -> bool:
            return all(clear_of(leaf_corners(o, a), pose[:2], layout.clearance - 1e-6) for o, a in others)

        if vp.fallback is None:
            assert clear(vp.pose), name
        else:
            assert not clear(vp.pose) and clear(vp.fallback), name
            fallbacks.add(name)
    assert "cabinet_0" in fallbacks and len(layout.viewpoints) == len(scene.receptacles)
