"""Tests of the laser odometry: scan conversion, frames, and a drive in the sim against its truth."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import pytest

from services.mapping.odometry import (
    LaserOdometry,
    OdometrySettings,
    beam_angles,
    body_velocity,
    project_se2,
    scan_points_in_base,
    se2_matrix,
    se2_of,
)
from services.sim_bridge.core import LASERS, SimCore
from services.sim_bridge.settings import SimBridgeSettings
from world.arrangement import sample_arrangement
from world.robot import BASE_LINK, ROBOT_RADIUS, rpy_matrix
from world.scene import Scene, box_corners_xy, load_scene
from world.sensors import LaserSpec, laser_angles

CLEARANCE = 0.05  # m kept between that circle and any footprint
MAX_POSITION_ERROR = 0.05  # m
MAX_YAW_ERROR = math.radians(2.0)


def wrap(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


# ---------------------------------------------------------------------------------------- pure parts


def test_points_in_base_filter_and_mount() -> None:
    """Only finite ranges within the limits are kept, moved into base_link and flattened to z = 0."""
    T = se2_matrix(0.2, -0.1, math.pi / 2)
    T[2, 3] = 0.2
    ranges = np.array([1.0, np.inf, -np.inf, np.nan, 0.1, 11.0, 2.0], dtype=np.float32)
    angles = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5, math.pi / 2])
    pts = scan_points_in_base(ranges, angles, T, min_range=0.3, max_range=10.0)
    np.testing.assert_allclose(pts, [[0.2, 0.9, 0.0], [-1.8, -0.1, 0.0]], atol=1e-9)


def test_beam_angles_from_spec_or_array() -> None:
    """Angles come from an array or from a LaserSpec-like angle_min / angle_increment."""
    spec = LaserSpec(num_rays=5, angle_min=-1.0, angle_max=1.0)
    np.testing.assert_allclose(beam_angles(spec, 5), laser_angles(spec))
    np.testing.assert_allclose(beam_angles(np.arange(3.0), 3), [0, 1, 2])
    with pytest.raises(ValueError):
        beam_angles(np.arange(3.0), 4)


def test_se2_helpers() -> None:
    """Projection drops z, roll and pitch; velocities come out in the body frame."""
    T = rpy_matrix(0.05, -0.03, 1.0)
    T[:3, 3] = (1.0, 2.0, 0.3)
    x, y, yaw = se2_of(project_se2(T))
    assert (x, y) == (1.0, 2.0) and yaw == pytest.approx(1.0, abs=1e-3)
    assert project_se2(T)[2, 3] == 0.0
    vx, wz = body_velocity(se2_matrix(1, 1, math.pi / 2), se2_matrix(1, 1.1, math.pi / 2 + 0.05), 0.1)
    assert vx == pytest.approx(1.0) and wz == pytest.approx(0.5)
    assert body_velocity(np.eye(4), np.eye(4), 0.0) == (0.0, 0.0)


def box_scan(spec: LaserSpec, x: float, y: float, size: tuple[float, float] = (5.0, 4.0)) -> np.ndarray:
    """Ranges of a laser at (x, y), yaw 0, inside a rectangular room [0, sx] x [0, sy]."""
    a = laser_angles(spec)
    c, s = np.cos(a), np.sin(a)
    with np.errstate(divide="ignore"):
        tx = np.where(c > 0, (size[0] - x) / c, np.where(c < 0, -x / c, np.inf))
        ty = np.where(s > 0, (size[1] - y) / s, np.where(s < 0, -y / s, np.inf))
    return np.minimum(tx, ty).astype(np.float32)


def test_frames_and_reset() -> None:
    """Standing still: the map pose is the initial pose, odom the identity; reset starts afresh."""
    spec = LaserSpec(num_rays=720, angle_min=-math.pi, angle_max=math.pi)
    start = se2_matrix(2.0, 1.5, 0.0)
    odo = LaserOdometry(OdometrySettings(), {"scan": np.eye(4)}, start)
    for k in range(5):
        est = odo.add_scans(0.1 * k, {"scan": (box_scan(spec, 2.0, 1.5), spec)})
    np.testing.assert_allclose(est.T_odom_base, np.eye(4), atol=1e-6)
    np.testing.assert_allclose(est.T_map_base, start, atol=1e-6)
    np.testing.assert_allclose(est.T_map_odom, start)
    assert est.velocity == pytest.approx((0.0, 0.0), abs=1e-6) and est.num_points == 720
    odo.reset(se2_matrix(3.0, 1.0, 0.5))
    assert odo.frames == 0 and odo.last is None
    with pytest.raises(KeyError):
        odo.add_scans(0.0, {"other": (box_scan(spec, 2.0, 1.5), spec)})


def test_the_merged_cloud_does_not_depend_on_the_order_the_scans_came_in() -> None:
    spec = LaserSpec(num_rays=360, angle_min=-math.pi, angle_max=math.pi)
    mounts = {"front": se2_matrix(0.2, 0.1, 0.5), "rear": se2_matrix(-0.2, -0.1, -2.6)}
    odo = LaserOdometry(OdometrySettings(), mounts, np.eye(4))
    front, rear = (box_scan(spec, 2.0, 1.5), spec), (box_scan(spec, 1.8, 1.4), spec)
    np.testing.assert_array_equal(odo.cloud({"front": front, "rear": rear}), odo.cloud({"rear": rear, "front": front}))


def test_no_valid_points_keeps_the_pose() -> None:
    """A scan with nothing in range neither crashes nor moves the estimate."""
    spec = LaserSpec(num_rays=16)
    odo = LaserOdometry(OdometrySettings(), {"scan": np.eye(4)}, se2_matrix(1.0, 1.0, 0.3))
    est = odo.add_scans(0.0, {"scan": (np.full(16, np.inf, np.float32), spec)})
    np.testing.assert_allclose(est.pose2d, (1.0, 1.0, 0.3))
    assert est.num_points == 0 and odo.frames == 0


def test_still_scans_keep_the_pose_and_moves_register() -> None:
    """With `still_median`, noisy scans from the same place keep the pose unregistered once the base is at
    rest; 2 cm of motion or half a degree of turn since the last registered scan is registered again, and
    so is every scan while the last registered ones still showed motion (a slow final approach)."""
    spec = LaserSpec(num_rays=720, angle_min=-math.pi, angle_max=math.pi)
    rng = np.random.default_rng(0)

    def noisy(x: float, y: float, yaw: float = 0.0) -> np.ndarray:
        turned = LaserSpec(num_rays=720, angle_min=-math.pi + yaw, angle_max=math.pi + yaw)
        return box_scan(turned, x, y) + rng.normal(0.0, 0.005, 720).astype(np.float32)

    odo = LaserOdometry(OdometrySettings(still_median=0.008), {"scan": np.eye(4)}, se2_matrix(2.0, 1.5, 0.0))
    first = odo.add_scans(0.0, {"scan": (noisy(2.0, 1.5), spec)})
    still = [odo.add_scans(0.1 * k, {"scan": (noisy(2.0, 1.5), spec)}) for k in range(1, 6)]
    assert first.registered and not any(e.registered for e in still) and odo.frames == 1
    assert still[-1].t == pytest.approx(0.5) and still[-1].velocity == (0.0, 0.0)
    np.testing.assert_array_equal(still[-1].T_map_base, first.T_map_base)
    moved = odo.add_scans(0.6, {"scan": (noisy(2.02, 1.5), spec)})
    assert moved.registered and moved.velocity[0] > 0.1  # 2 cm in 0.1 s
    assert odo.add_scans(0.7, {"scan": (noisy(2.02, 1.5), spec)}).registered  # it was moving: not yet at rest
    assert not odo.add_scans(0.8, {"scan": (noisy(2.02, 1.5), spec)}).registered
    assert odo.add_scans(0.9, {"scan": (noisy(2.02, 1.5, math.radians(0.5)), spec)}).registered
    always = LaserOdometry(OdometrySettings(still_median=0.0), {"scan": np.eye(4)}, se2_matrix(2.0, 1.5, 0.0))
    assert all(always.add_scans(0.1 * k, {"scan": (noisy(2.0, 1.5), spec)}).registered for k in range(3))


# ---------------------------------------------------------------------------------------- sim drive


@dataclass
class Drive:
    """Scans with sim time and the true base pose at each, recorded along a drive; the core at the end."""

    core: SimCore
    times: list[float]
    scans: list[dict[str, np.ndarray]]
    T_base: list[np.ndarray]


def route(scene: Scene) -> np.ndarray:
    """0.5 m ahead of the dock, then a right turn and 0.5 m: (x, y, yaw) waypoints."""
    d = scene.dock
    p1 = (d.x + 0.5 * math.cos(d.yaw), d.y + 0.5 * math.sin(d.yaw))
    yaw = d.yaw - math.pi / 2
    return np.array([[*p1, d.yaw], [p1[0] + 0.5 * math.cos(yaw), p1[1] + 0.5 * math.sin(yaw), yaw]])


def clear_of_footprints(scene: Scene, xy: np.ndarray, margin: float) -> bool:
    """Whether discs of radius margin at the points stay clear of every furniture and container box."""
    for b in [*scene.furniture, *scene.containers]:
        corners = box_corners_xy(b.center, b.size, b.yaw)
        lo, hi = corners.min(axis=0) - margin, corners.max(axis=0) + margin
        if np.any(np.all((xy > lo) & (xy < hi), axis=1)):
            return False
    room = np.array([scene.room.size_x, scene.room.size_y])
    return bool(np.all((xy > margin) & (xy < room - margin)))


def polyline(points: np.ndarray, step: float = 0.02) -> np.ndarray:
    """Points every `step` along a polyline."""
    out = [points[:1]]
    for a, b in zip(points[:-1], points[1:], strict=True):
        n = max(int(np.ceil(np.linalg.norm(b - a) / step)), 1)
        out.append(a + np.linspace(0, 1, n + 1)[1:, None] * (b - a))
    return np.vstack(out)


@pytest.fixture(scope="module")
def drive() -> Drive:
    """Drive the route in the default scene, recording every scan with the true base pose."""
    settings = SimBridgeSettings()
    scene = load_scene(settings.scene_file)
    core = SimCore(settings, scene, sample_arrangement(scene, 0))
    path = route(scene)
    planned = polyline(np.vstack([[scene.dock.x, scene.dock.y], path[:, :2]]))
    assert clear_of_footprints(scene, planned, ROBOT_RADIUS + CLEARANCE)
    done: list[object] = []
    core.follow_path(path, 0.3, 0.6, done.append)
    out = Drive(core, [], [], [])
    while not done and core.time < 30.0:
        r = core.step()
        if r.scans is not None:
            out.times.append(r.time)
            out.scans.append(r.scans)
            out.T_base.append(core.sim.robot.frame_pose(BASE_LINK))
    assert done and done[0].success, done
    return out


def mounts(core: SimCore) -> dict[str, np.ndarray]:
    """T_base_laser of each laser topic, from the robot's links."""
    T_wb = np.linalg.inv(core.sim.robot.frame_pose(BASE_LINK))
    return {topic: T_wb @ core.sim.robot.frame_pose(link) for topic, link in LASERS.items()}


def test_sim_drive_odometry_matches_truth(drive: Drive) -> None:
    """Along the drive the estimated map pose stays within a few centimetres and degrees of the truth."""
    core, scene = drive.core, drive.core.sim.scene
    dock = se2_matrix(scene.dock.x, scene.dock.y, scene.dock.yaw)
    np.testing.assert_allclose(drive.T_base[0][:2, 3], dock[:2, 3], atol=1e-3 + 0.3 * core.dt)  # one step driven
    odo = LaserOdometry(OdometrySettings(), mounts(core), dock)
    spec = core.laser_spec
    pos_err, yaw_err, elapsed, speeds = [], [], 0.0, []
    for t, scans, T_true in zip(drive.times, drive.scans, drive.T_base, strict=True):
        t0 = time.perf_counter()
        est = odo.add_scans(t, {topic: (ranges, spec) for topic, ranges in scans.items()})
        elapsed += time.perf_counter() - t0
        x, y, yaw = est.pose2d
        tx, ty, tyaw = se2_of(T_true)
        pos_err.append(math.hypot(x - tx, y - ty))
        yaw_err.append(abs(wrap(yaw - tyaw)))
        speeds.append(est.velocity[0])
    moved = math.dist(drive.T_base[0][:2, 3], drive.T_base[-1][:2, 3])
    ms = 1e3 * elapsed / len(drive.times)
    print(f"\n{len(drive.times)} scan pairs, {moved:.2f} m end to end: final {1e3 * pos_err[-1]:.1f} mm "
          f"{math.degrees(yaw_err[-1]):.2f} deg, max {1e3 * max(pos_err):.1f} mm "
          f"{math.degrees(max(yaw_err)):.2f} deg; {ms:.2f} ms per scan pair")
    assert moved > 0.6
    assert max(pos_err) < MAX_POSITION_ERROR and max(yaw_err) < MAX_YAW_ERROR
    assert max(speeds) == pytest.approx(0.3, abs=0.1) and min(speeds) > -0.05
    np.testing.assert_allclose(est.T_map_odom, dock)
    np.testing.assert_allclose(est.T_map_base, dock @ est.T_odom_base)


def test_odometry_is_the_same_on_the_same_scans(drive: Drive) -> None:
    """Two passes over the same scans give bit-identical poses (one registration thread; with kiss-icp's
    automatic threads this fails: a bench run and its replay differ)."""
    spec = drive.core.laser_spec
    dock = se2_matrix(drive.core.sim.scene.dock.x, drive.core.sim.scene.dock.y, drive.core.sim.scene.dock.yaw)
    passes = []
    for _ in range(2):
        odo = LaserOdometry(OdometrySettings(), mounts(drive.core), dock)
        passes.append([odo.add_scans(t, {topic: (r, spec) for topic, r in scans.items()}).T_map_base
                       for t, scans in zip(drive.times, drive.scans, strict=True)])
    assert OdometrySettings().max_threads == 1
    assert all(np.array_equal(a, b) for a, b in zip(*passes, strict=True))
