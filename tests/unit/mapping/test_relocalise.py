"""Relocalisation: the first scans of a task placed on the layout from anywhere in the room, or refused."""

from __future__ import annotations

import math

import numpy as np

from services.mapping.core import MappingCore, Scan, home_grids
from services.mapping.localise import LayoutLocaliser, LocalisationSettings, layout_outline, se2
from services.mapping.odometry import se2_matrix
from services.mapping.relocalise import RelocalisationSettings, Relocaliser
from services.mapping.settings import MappingSettings
from services.sim_bridge.core import LASERS, SimCore
from services.sim_bridge.settings import SimBridgeSettings
from support.layout_scans import LASER_HEIGHT, box, scan_points
from world.robot import BASE_LINK
from world.scene import DEFAULT_SCENE, load_scene, scene_solids
from world.sensors import laser_angles

SCENE = load_scene(DEFAULT_SCENE)


def base_cloud(solids, x: float, y: float, yaw: float, seed: int = 0) -> np.ndarray:
    """One scan from a base at (x, y, yaw), in the base frame."""
    T = se2(x, y, yaw)
    return (scan_points(solids, x, y, yaw, seed) - T[:2, 2]) @ T[:2, :2]


def clear_of_furniture(solids, x: float, y: float, margin: float = 0.2) -> bool:
    for s in solids:
        T = np.asarray(s.pose)
        if s.kind != "box" or abs(T[2, 3] - LASER_HEIGHT) > s.size[2] / 2:
            continue
        local = T[:2, :2].T @ (np.array([x, y]) - T[:2, 3])
        if abs(local[0]) < s.size[0] / 2 + margin and abs(local[1]) < s.size[1] / 2 + margin:
            return False
    return True


def relocaliser(solids) -> Relocaliser:
    return Relocaliser(LayoutLocaliser(layout_outline(solids, LASER_HEIGHT, 0.02), LocalisationSettings()),
                       RelocalisationSettings())


def test_poses_across_the_home_are_found_or_refused_never_wrong() -> None:
    solids = scene_solids(SCENE)
    rel = relocaliser(solids)
    rng = np.random.default_rng(3)
    found = tried = 0
    while tried < 12:
        x, y = rng.uniform(rel.lo + 0.4, rel.hi - 0.4)
        yaw = rng.uniform(-math.pi, math.pi)
        if not clear_of_furniture(solids, x, y):
            continue
        tried += 1
        cloud = base_cloud(solids, x, y, yaw, seed=tried)
        assert rel.doubts(cloud, (SCENE.dock.x, SCENE.dock.y, SCENE.dock.yaw)) or math.hypot(
            x - SCENE.dock.x, y - SCENE.dock.y) < 0.3
        r = rel.search(cloud)
        if r is None:
            continue
        found += 1
        turn = abs((r.pose[2] - yaw + math.pi) % (2 * math.pi) - math.pi)
        assert math.hypot(r.pose[0] - x, r.pose[1] - y) < 0.03 and turn < math.radians(1.0), ((x, y, yaw), r)
    assert found >= 9


def test_the_hint_stands_where_the_scan_fits_it() -> None:
    solids = scene_solids(SCENE)
    dock = (SCENE.dock.x, SCENE.dock.y, SCENE.dock.yaw)
    assert not relocaliser(solids).doubts(base_cloud(solids, *dock), dock)


def test_a_symmetric_room_is_left_unresolved() -> None:
    room = [box(2.0, -0.05, 4.2, 0.1), box(2.0, 3.05, 4.2, 0.1), box(-0.05, 1.5, 0.1, 3.2), box(4.05, 1.5, 0.1, 3.2)]
    rel = relocaliser(room)
    assert rel.search(base_cloud(room, 1.0, 1.0, 0.3)) is None  # (3, 2, 0.3 + π) sees the same walls


def test_a_core_started_far_from_the_robot_re_anchors_on_its_first_scans() -> None:
    settings = SimBridgeSettings()
    sim = SimCore(settings, SCENE, None)
    T_wb = np.linalg.inv(sim.sim.robot.frame_pose(BASE_LINK))
    mounts = {link: T_wb @ sim.sim.robot.frame_pose(link) for link in LASERS.values()}
    angles = laser_angles(sim.laser_spec)
    wrong = se2_matrix(SCENE.dock.x + 1.5, SCENE.dock.y - 1.0, SCENE.dock.yaw + 1.0)
    specs = home_grids(MappingSettings(), SCENE.room.size_x, SCENE.room.size_y)
    core = MappingCore(MappingSettings(), *specs, mounts, wrong, scene_solids(SCENE))
    off = MappingSettings(relocalisation={"enabled": False})
    stays = MappingCore(off, *specs, mounts, wrong, scene_solids(SCENE))
    while sim.time < 0.35:
        r = sim.step()
        if r.scans is not None:
            scans = {LASERS[k]: Scan(v, angles, sim.laser_spec.range_max) for k, v in r.scans.items()}
            est, kept = core.add_scans(r.time, scans), stays.add_scans(r.time, scans)
    x, y, yaw = sim.sim.robot.base_pose()
    assert len(core.anchors) == 1 and not stays.anchors
    assert math.hypot(est.pose2d[0] - x, est.pose2d[1] - y) < 0.02 and abs(est.pose2d[2] - yaw) < math.radians(1)
    assert math.hypot(kept.pose2d[0] - x, kept.pose2d[1] - y) > 1.0
