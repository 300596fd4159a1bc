"""Tests of the localisation against the layout: outlines, registration, refusals, and the mapping core's fixes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.mapping.core import MappingCore, Scan, home_grids
from services.mapping.localise import LayoutLocaliser, LocalisationSettings, layout_outline, se2
from services.mapping.odometry import se2_matrix, se2_of
from services.mapping.settings import MappingSettings
from services.sim_bridge.core import LASERS, SimCore
from services.sim_bridge.settings import SimBridgeSettings
from support.layout_scans import LASER_HEIGHT, box, scan_points
from world.robot import BASE_LINK
from world.scene import DEFAULT_SCENE, load_scene, scene_solids
from world.sensors import laser_angles


def moved(points: np.ndarray, dx: float, dy: float, dyaw: float) -> np.ndarray:
    """Points under a planar transform (the odometry's error)."""
    T = se2(dx, dy, dyaw)
    return points @ T[:2, :2].T + T[:2, 2]


def test_outline_samples_the_cut_boxes_with_outward_normals() -> None:
    """Only boxes reaching the plane count; samples lie on the edges, normals point away from the box."""
    solids = [box(1.0, 2.0, 0.4, 0.2, yaw=0.3), box(5.0, 5.0, 1.0, 1.0, z=1.5, sz=0.4)]
    out = layout_outline(solids, LASER_HEIGHT, 0.01)
    assert len(out.points) == pytest.approx(2 * (40 + 20), abs=4)
    center = np.array([1.0, 2.0])
    assert np.all(np.einsum("ij,ij->i", out.points - center, out.normals) > 0)  # outward
    np.testing.assert_allclose(np.linalg.norm(out.normals, axis=1), 1.0)
    local = (out.points - center) @ np.array([[math.cos(0.3), -math.sin(0.3)], [math.sin(0.3), math.cos(0.3)]])
    on_edge = np.isclose(np.abs(local[:, 0]), 0.2, atol=1e-9) | np.isclose(np.abs(local[:, 1]), 0.1, atol=1e-9)
    assert on_edge.all()
    with pytest.raises(ValueError, match="lasers' height"):
        layout_outline(solids[1:], LASER_HEIGHT, 0.01)


def test_registration_recovers_the_drift_in_a_home() -> None:
    """A scan of the default home placed 4 cm and 1° off is moved back to within 3 mm and 0.1°."""
    solids = scene_solids(load_scene(DEFAULT_SCENE))
    loc = LayoutLocaliser(layout_outline(solids, LASER_HEIGHT, 0.02), LocalisationSettings())
    truth = scan_points(solids, 2.0, 1.6, 0.4)
    fix = loc.register(moved(truth, 0.03, -0.025, math.radians(1.0)))
    assert fix is not None and fix.inliers > 0.9
    back = moved(moved(truth, 0.03, -0.025, math.radians(1.0)), *fix.shift)
    assert np.abs(back - truth).max() < 0.003 + 0.002 * np.linalg.norm(truth - truth.mean(axis=0), axis=1).max()
    err = se2(*fix.shift) @ se2(0.03, -0.025, math.radians(1.0))
    assert math.hypot(err[0, 2], err[1, 2]) < 0.003 and abs(math.atan2(err[1, 0], err[0, 0])) < math.radians(0.1)


def test_registration_ignores_what_the_layout_does_not_have() -> None:
    """A third of the points on something not in the layout (an open door, a person) still gives the fix."""
    solids = scene_solids(load_scene(DEFAULT_SCENE))
    loc = LayoutLocaliser(layout_outline(solids, LASER_HEIGHT, 0.02), LocalisationSettings())
    truth = scan_points(solids, 2.0, 1.6, 0.4)
    rng = np.random.default_rng(1)
    door = np.array([2.6, 1.2]) + np.outer(rng.uniform(0, 0.6, len(truth) // 2), [0.6, 0.8])
    off = moved(np.vstack([truth, door]), -0.02, 0.02, math.radians(-0.5))
    fix = loc.register(off)
    assert fix is not None
    err = se2(*fix.shift) @ se2(-0.02, 0.02, math.radians(-0.5))
    assert math.hypot(err[0, 2], err[1, 2]) < 0.004


def test_registration_refuses_what_it_cannot_pin_down() -> None:
    """One straight wall leaves the slide along it free; too few points near the outline; a jump too far."""
    wall = [box(2.0, -0.05, 6.0, 0.1)]
    loc = LayoutLocaliser(layout_outline(wall, LASER_HEIGHT, 0.02), LocalisationSettings())
    along = np.column_stack([np.linspace(0.5, 3.5, 300), np.full(300, 0.004)])
    assert loc.register(along) is None
    room = scene_solids(load_scene(DEFAULT_SCENE))
    loc = LayoutLocaliser(layout_outline(room, LASER_HEIGHT, 0.02), LocalisationSettings())
    truth = scan_points(room, 2.0, 1.6, 0.4)
    assert loc.register(truth[:50]) is None  # fewer than min_points
    assert loc.register(truth + [0.5, 0.5]) is None  # nothing within max_distance
    narrow = LayoutLocaliser(loc.outline, LocalisationSettings(max_correction=0.01))
    assert narrow.register(moved(truth, 0.03, 0.0, 0.0)) is None


def test_mapping_core_corrects_a_wrong_start() -> None:
    """Started 3 cm and 0.6° off the robot's true pose, the core's pose is within 5 mm after a second of scans
    (the base at rest: fixed until the fixes settle), and without the layout it stays off."""
    settings = SimBridgeSettings()
    scene = load_scene(settings.scene_file)
    sim = SimCore(settings, scene, None)
    T_wb = np.linalg.inv(sim.sim.robot.frame_pose(BASE_LINK))
    mounts = {link: T_wb @ sim.sim.robot.frame_pose(link) for link in LASERS.values()}
    angles = laser_angles(sim.laser_spec)
    wrong = se2_matrix(scene.dock.x + 0.02, scene.dock.y - 0.022, scene.dock.yaw + math.radians(0.6))
    mapping = MappingSettings()
    specs = home_grids(mapping, scene.room.size_x, scene.room.size_y)
    fixed = MappingCore(mapping, *specs, mounts, wrong, scene_solids(scene))
    unfixed = MappingCore(mapping, *specs, mounts, wrong)
    while sim.time < 1.05:
        r = sim.step()
        if r.scans is not None:
            scans = {LASERS[k]: Scan(v, angles, sim.laser_spec.range_max) for k, v in r.scans.items()}
            est, raw = fixed.add_scans(r.time, scans), unfixed.add_scans(r.time, scans)
            t_scan = r.time
    x, y, yaw = sim.sim.robot.base_pose()
    ex, ey, eyaw = est.pose2d
    assert math.hypot(ex - x, ey - y) < 0.005 and abs(eyaw - yaw) < math.radians(0.1)
    assert fixed.fixes and fixed.fix_settled and not unfixed.fixes  # at rest the fixes stop once they settle
    assert math.hypot(raw.pose2d[0] - x, raw.pose2d[1] - y) > 0.02
    np.testing.assert_allclose(fixed.pose_at(t_scan), est.T_map_base)
    assert se2_of(est.T_map_odom) != pytest.approx(se2_of(wrong))
