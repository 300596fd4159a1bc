"""Tests of the laser scanner and the RGB-D camera models."""

from __future__ import annotations

from math import pi

import numpy as np
import pytest

from services.sim_bridge.raycast import BatchRaycaster
from services.sim_bridge.sensors import render_rgbd, simulate_scan
from world.geometry import Solid, pose_xyz_yaw
from world.sensors import CameraSpec, LaserSpec, camera_rays, intrinsics, laser_angles, scan_to_points

# optical frame (z forward, x right, y down) looking along world +x, camera at height 1 m
R_WORLD_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def camera_pose(x: float = 0.0, y: float = 0.0, z: float = 1.0) -> np.ndarray:
    """World pose of an optical frame at (x, y, z) looking along world +x."""
    T = np.eye(4)
    T[:3, :3] = R_WORLD_OPTICAL
    T[:3, 3] = (x, y, z)
    return T


def front_wall(distance: float = 2.0, width: float = 20.0, label: int = 0x0305) -> Solid:
    """A wall whose near face is the plane x = distance, `width` wide (centred on y = 0), 20 m high."""
    size = (0.1, width, 20.0)
    return Solid("wall", "box", size, pose_xyz_yaw(distance + 0.05, 0, 0), (0.8, 0.6, 0.4), label)


def test_laser_angles_follow_laserscan_semantics() -> None:
    spec = LaserSpec()
    a = laser_angles(spec)
    assert len(a) == 1440
    assert a[0] == pytest.approx(-3 * pi / 4) and a[-1] == pytest.approx(3 * pi / 4)
    assert spec.angle_increment == pytest.approx((spec.angle_max - spec.angle_min) / 1439)
    assert laser_angles(spec) is a


def test_laser_wall_ranges_are_analytic_and_misses_are_inf() -> None:
    spec = LaserSpec(num_rays=721)
    caster = BatchRaycaster([front_wall(2.0, width=2.0)])
    T = pose_xyz_yaw(0.0, 0.0, 0.3)
    ranges = simulate_scan(caster, T, spec)
    assert ranges.dtype == np.float32
    a = laser_angles(spec)
    expected = 2.0 / np.cos(a)
    hits = (np.abs(a) < pi / 2) & (np.abs(2.0 * np.tan(a)) < 1.0) & (expected <= spec.range_max)
    np.testing.assert_allclose(ranges[hits], expected[hits], atol=1e-5)
    assert np.all(np.isposinf(ranges[np.abs(a) > pi / 2]))
    assert np.all(np.isposinf(ranges[np.abs(2.0 * np.tan(a)) > 1.01]))


def test_laser_pose_noise_and_points() -> None:
    spec = LaserSpec(num_rays=361, angle_min=-pi / 4, angle_max=pi / 4)
    caster = BatchRaycaster([front_wall(3.0)])
    # laser at x=1, turned by 0.1 rad: the wall is 2 m away along world x
    T = pose_xyz_yaw(1.0, 0.0, 0.3, 0.1)
    clean = simulate_scan(caster, T, spec)
    noisy = simulate_scan(caster, T, spec, rng=np.random.default_rng(0))
    ok = np.isfinite(clean)
    assert ok.sum() > 300
    assert 0.002 < np.std(noisy[ok] - clean[ok]) < 0.008
    points = scan_to_points(clean, spec)
    assert points.shape == (ok.sum(), 3)
    world = points @ T[:3, :3].T + T[:3, 3]
    np.testing.assert_allclose(world[:, 0], 3.0, atol=1e-5)
    np.testing.assert_allclose(world[:, 2], 0.3, atol=1e-9)


def test_laser_too_close_is_minus_inf() -> None:
    spec = LaserSpec(num_rays=11, angle_min=-0.1, angle_max=0.1, range_min=0.5)
    ranges = simulate_scan(BatchRaycaster([front_wall(0.2)]), pose_xyz_yaw(0, 0, 0), spec)
    assert np.all(np.isneginf(ranges))
    assert len(scan_to_points(ranges, spec)) == 0


def test_intrinsics_and_rays() -> None:
    spec = CameraSpec()
    K = intrinsics(spec)
    assert K[0, 0] == K[1, 1] == pytest.approx(80.0 / np.tan(np.radians(35.0)))
    assert (K[0, 2], K[1, 2]) == (79.5, 59.5)
    rays = camera_rays(spec)
    assert rays.shape == (120, 160, 3)
    np.testing.assert_allclose(np.linalg.norm(rays, axis=-1), 1.0)
    assert rays[0, 0, 0] < 0 and rays[0, 0, 1] < 0  # top-left pixel looks left (-x) and up (-y)
    # horizontal field of view between the outer pixel edges
    edge = np.arctan((np.array([-0.5, spec.width - 0.5]) - K[0, 2]) / K[0, 0])
    assert np.degrees(edge[1] - edge[0]) == pytest.approx(70.0)
    assert camera_rays(spec) is rays


def test_camera_depth_of_a_fronto_parallel_wall_is_z_depth() -> None:
    spec = CameraSpec(width=64, height=48, hfov_deg=60.0)
    wall = front_wall(2.0)
    caster = BatchRaycaster([wall])
    frame = render_rgbd(caster, [wall], camera_pose(), spec)
    assert frame.depth.shape == (48, 64) and frame.depth.dtype == np.float32
    np.testing.assert_allclose(frame.depth, 2.0, atol=1e-5)
    assert frame.labels.dtype == np.uint16 and np.all(frame.labels == wall.label)
    assert frame.color.shape == (48, 64, 3) and frame.color.dtype == np.uint8
    assert np.all(frame.color > 0)


def test_camera_misses_are_nan_and_principal_ray_hits_centre() -> None:
    spec = CameraSpec(width=80, height=60)
    ball = Solid("ball", "sphere", (0.05, 0.05, 0.05), pose_xyz_yaw(2.0, 0.0, 1.0), (1.0, 0.0, 0.0), 42)
    caster = BatchRaycaster([ball])
    frame = render_rgbd(caster, None, camera_pose(), spec)
    mask = frame.labels == 42
    assert np.array_equal(mask, np.isfinite(frame.depth))
    assert np.all(frame.labels[~mask] == 0) and np.all(frame.color[~mask] == 0)
    assert mask[29:31, 39:41].all()  # the 2x2 pixels around the principal point (39.5, 29.5)
    v, u = np.nonzero(mask)
    assert (u.mean(), v.mean()) == pytest.approx((39.5, 29.5), abs=0.3)
    d = R_WORLD_OPTICAL @ camera_rays(spec)[29, 39]  # the pixel next to the principal point
    b = d @ np.array([2.0, 0.0, 0.0])
    t = b - np.sqrt(b**2 - 4.0 + 0.05**2)
    assert frame.depth[29, 39] == pytest.approx(t * camera_rays(spec)[29, 39, 2], abs=1e-3)
    assert frame.color[mask][:, 0].min() > 0 and frame.color[mask][:, 1:].max() == 0


def test_camera_far_clip_and_shading() -> None:
    spec = CameraSpec(width=32, height=24, far=1.5)
    caster = BatchRaycaster([front_wall(2.0)])
    frame = render_rgbd(caster, None, camera_pose(), spec)
    assert np.all(np.isnan(frame.depth)) and np.all(frame.labels == 0)
    # a cube seen edge-on shows two faces with different shading, deterministically
    cube = Solid("cube", "box", (0.5, 0.5, 0.5), pose_xyz_yaw(2.0, 0.0, 1.0, pi / 4), (0.5, 0.5, 0.9), 9)
    caster = BatchRaycaster([cube])
    frame = render_rgbd(caster, None, camera_pose(), CameraSpec())
    left, right = frame.color[60, 70], frame.color[60, 90]
    assert frame.labels[60, 70] == frame.labels[60, 90] == 9
    assert not np.array_equal(left, right)
    again = render_rgbd(caster, None, camera_pose(), CameraSpec())
    assert np.array_equal(again.color, frame.color)
