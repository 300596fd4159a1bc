"""Tests of the log-odds occupancy grid: synthetic scans, then the sim's scans from true laser poses."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import pytest

from services.mapping.occupancy import OccupancyGrid2D, OccupancySettings
from services.mapping.odometry import se2_matrix
from services.sim_bridge.core import LASERS, SimCore
from services.sim_bridge.settings import SimBridgeSettings
from world.arrangement import sample_arrangement
from world.grid import GridSpec
from world.robot import BASE_LINK
from world.scene import Scene, box_corners_xy, load_scene
from world.sensors import laser_angles

RES = 0.05
WALL_X = 3.025  # mid-cell, so hits do not straddle two columns


def wall_scan(n: int = 121, half_fov: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Ranges and angles of a laser at (1, 2) facing +x to a wall at x = WALL_X."""
    angles = np.linspace(-half_fov, half_fov, n)
    return ((WALL_X - 1.0) / np.cos(angles)).astype(np.float32), angles


@pytest.fixture
def grid() -> OccupancyGrid2D:
    """An empty 4 m x 4 m grid at 5 cm."""
    return OccupancyGrid2D(GridSpec(0.0, 0.0, RES, 80, 80))


def cell(spec: GridSpec, x: float, y: float) -> tuple[int, int]:
    """(row, col) of a map point."""
    r, c, inside = spec.cells_of(np.array([[x, y]]))
    assert inside[0]
    return int(r[0]), int(c[0])


def test_wall_scan_marks_wall_occupied_and_the_way_free(grid: OccupancyGrid2D) -> None:
    """A wall ahead: its cells occupied, the cells up to it free, behind it and outside the fan unknown."""
    ranges, angles = wall_scan()
    grid.integrate(se2_matrix(1.0, 2.0, 0.0), ranges, angles, 10.0)
    occ, free, unknown = grid.occupied(), grid.free(), grid.unknown()
    half = (WALL_X - 1.0) * math.tan(0.3)
    wall_col = cell(grid.spec, WALL_X, 2.0)[1]
    wall_rows = [cell(grid.spec, WALL_X, y)[0] for y in np.linspace(2.0 - half + 0.05, 2.0 + half - 0.05, 20)]
    assert occ[wall_rows, wall_col].all()
    assert occ[:, :wall_col].sum() == 0 and occ[:, wall_col + 1:].sum() == 0
    for x in np.arange(1.0, WALL_X - 0.06, 0.05):
        assert free[cell(grid.spec, x, 2.0)]
    assert unknown[cell(grid.spec, WALL_X + 0.3, 2.0)]
    assert unknown[cell(grid.spec, 0.5, 2.0)] and unknown[cell(grid.spec, 2.0, 3.5)]
    assert grid.probabilities()[unknown].tolist() == [0.5] * int(unknown.sum())


def test_rotated_laser_pose(grid: OccupancyGrid2D) -> None:
    """The beams follow the laser's yaw: facing +y, the wall is hit above the laser."""
    ranges, angles = wall_scan()
    grid.integrate(se2_matrix(2.0, 1.0, math.pi / 2), ranges, angles, 10.0)
    assert grid.occupied()[cell(grid.spec, 2.0, WALL_X)]
    assert grid.free()[cell(grid.spec, 2.0, 2.0)]
    assert not grid.occupied()[:, cell(grid.spec, WALL_X, 2.0)[1]].any()


def test_msg_data_semantics(grid: OccupancyGrid2D) -> None:
    """int8 row-major data: -1 where unknown, 0..100 elsewhere, low for free, high for occupied."""
    ranges, angles = wall_scan()
    for _ in range(3):
        grid.integrate(se2_matrix(1.0, 2.0, 0.0), ranges, angles, 10.0)
    data = grid.to_msg_data()
    assert data.dtype == np.int8 and data.shape == (80 * 80,)
    values = set(np.unique(data).tolist())
    assert -1 in values and values <= {-1, *range(101)}
    grid2d = data.reshape(80, 80)
    assert grid2d[cell(grid.spec, WALL_X, 2.0)] > 65
    assert 0 <= grid2d[cell(grid.spec, 2.0, 2.0)] < 35
    assert (grid2d == -1).sum() == grid.unknown().sum()


def test_inf_ranges_free_up_to_range_max_without_hits(grid: OccupancyGrid2D) -> None:
    """No return: free space up to range_max, no endpoint, unknown beyond; -inf and NaN rays add nothing."""
    _, angles = wall_scan()
    ranges = np.full(angles.shape, np.inf, dtype=np.float32)
    grid.integrate(se2_matrix(1.0, 2.0, 0.0), ranges, angles, 1.5)
    assert not grid.occupied().any()
    assert grid.free()[cell(grid.spec, 2.4, 2.0)]
    assert grid.unknown()[cell(grid.spec, 2.6, 2.0)]
    other = OccupancyGrid2D(grid.spec)
    junk = np.where(np.arange(angles.size) % 2 == 0, -np.inf, np.nan).astype(np.float32)
    other.integrate(se2_matrix(1.0, 2.0, 0.0), junk, angles, 10.0)
    assert other.unknown().all()


def test_ranges_at_range_max_are_not_hits(grid: OccupancyGrid2D) -> None:
    """A reading clipped to range_max is treated as no return."""
    _, angles = wall_scan()
    grid.integrate(se2_matrix(1.0, 2.0, 0.0), np.full(angles.shape, 1.5, np.float32), angles, 1.5)
    assert not grid.occupied().any() and grid.free().any()


def test_log_odds_clamped(grid: OccupancyGrid2D) -> None:
    """Repeated evidence saturates at p_min / p_max, so a cell can still change its mind."""
    ranges, angles = wall_scan()
    for _ in range(60):
        grid.integrate(se2_matrix(1.0, 2.0, 0.0), ranges, angles, 10.0)
    p, s = grid.probabilities(), grid.settings
    assert p.max() == pytest.approx(s.p_max, abs=1e-5) and p.min() == pytest.approx(s.p_min, abs=1e-5)
    for _ in range(10):  # the wall is gone
        grid.integrate(se2_matrix(1.0, 2.0, 0.0), np.full(angles.shape, np.inf, np.float32), angles, 10.0)
    assert not grid.occupied().any()


def test_inflated_free_keeps_clear_of_obstacles(grid: OccupancyGrid2D) -> None:
    """Free cells near the wall are removed by the inflation radius, far ones kept."""
    ranges, angles = wall_scan()
    grid.integrate(se2_matrix(1.0, 2.0, 0.0), ranges, angles, 10.0)
    safe = grid.inflated_free(0.3)
    assert safe[cell(grid.spec, 1.5, 2.0)]
    assert not safe[cell(grid.spec, WALL_X - 0.2, 2.0)] and grid.free()[cell(grid.spec, WALL_X - 0.2, 2.0)]
    assert not (safe & ~grid.free()).any()
    assert not grid.inflated_free(0.3, unknown_is_obstacle=True)[cell(grid.spec, 1.05, 2.0)]


def test_settings_reject_nonsense() -> None:
    """A hit model that says 'free' is refused."""
    with pytest.raises(ValueError):
        OccupancySettings(p_hit=0.4)


# ---------------------------------------------------------------------------------------- from the sim


@dataclass
class Drive:
    """What a drive recorded at each scan: scans, true base and laser poses; the core at the end."""

    core: SimCore
    scans: list[dict[str, np.ndarray]]
    T_base: list[np.ndarray]
    T_lasers: list[dict[str, np.ndarray]]


def route(scene: Scene) -> np.ndarray:
    """0.5 m ahead of the dock, then a right turn and 0.5 m: (x, y, yaw) waypoints."""
    d = scene.dock
    p1 = (d.x + 0.5 * math.cos(d.yaw), d.y + 0.5 * math.sin(d.yaw))
    yaw = d.yaw - math.pi / 2
    return np.array([[*p1, d.yaw], [p1[0] + 0.5 * math.cos(yaw), p1[1] + 0.5 * math.sin(yaw), yaw]])


@pytest.fixture(scope="module")
def drive() -> Drive:
    """Drive the route in the default scene, recording every scan with the true poses."""
    settings = SimBridgeSettings()
    scene = load_scene(settings.scene_file)
    core = SimCore(settings, scene, sample_arrangement(scene, 0))
    done: list[object] = []
    core.follow_path(route(scene), 0.3, 0.6, done.append)
    out = Drive(core, [], [], [])
    while not done and core.time < 30.0:
        r = core.step()
        if r.scans is not None:
            out.scans.append(r.scans)
            out.T_base.append(core.sim.robot.frame_pose(BASE_LINK))
            out.T_lasers.append({k: core.sim.robot.frame_pose(link) for k, link in LASERS.items()})
    assert done and done[0].success, done
    return out


def room_grid(scene: Scene) -> GridSpec:
    """A 5 cm grid over the room and its walls."""
    t = scene.room.wall_thickness
    return GridSpec.covering(-t, -t, scene.room.size_x + t, scene.room.size_y + t, RES)


@pytest.fixture(scope="module")
def mapped(drive: Drive) -> tuple[OccupancyGrid2D, float]:
    """The grid from every scan of the drive at the true laser poses; and ms per scan."""
    grid = OccupancyGrid2D(room_grid(drive.core.sim.scene))
    spec = drive.core.laser_spec
    angles = laser_angles(spec)
    t0 = time.perf_counter()
    for scans, poses in zip(drive.scans, drive.T_lasers, strict=True):
        for topic, ranges in scans.items():
            grid.integrate(poses[topic], ranges, angles, spec.range_max)
    ms = 1e3 * (time.perf_counter() - t0) / (2 * len(drive.scans))
    return grid, ms


def nearest_counter(scene: Scene, xy: np.ndarray) -> object:
    """The counter whose footprint centre is nearest to a point."""
    counters = [f for f in scene.furniture if f.kind == "counter"]
    return min(counters, key=lambda f: math.dist(f.center[:2], xy))


def edge_samples(box: object, inset: float = 0.001, step: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """(N,2) points along the footprint's edges, just inside it, and the edges' outward normals."""
    corners = box_corners_xy(box.center, box.size, box.yaw)  # counter-clockwise
    pts, normals = [], []
    for a, b in zip(corners, np.roll(corners, -1, axis=0), strict=True):
        along = (b - a) / np.linalg.norm(b - a)
        out = np.array([along[1], -along[0]])
        n = max(int(np.linalg.norm(b - a) / step), 2)
        pts.append(a + np.linspace(0.02, 0.98, n)[:, None] * (b - a) - inset * out)
        normals.append(np.tile(out, (n, 1)))
    return np.vstack(pts), np.vstack(normals)


def visible(drive: Drive, pts: np.ndarray, normals: np.ndarray, max_incidence_deg: float = 60.0,
            every: int = 5) -> np.ndarray:
    """Which edge points some laser saw along the drive: in field of view and range, not occluded, not
    grazing (the ray within max_incidence_deg of the face's normal)."""
    spec, caster = drive.core.laser_spec, drive.core.caster
    seen = np.zeros(len(pts), dtype=bool)
    for poses in drive.T_lasers[::every]:
        for T in poses.values():
            v = np.column_stack([pts, np.full(len(pts), T[2, 3])]) - T[:3, 3]
            dist = np.linalg.norm(v, axis=1)
            u = v / dist[:, None]
            local = v @ T[:3, :3]
            bearing = np.arctan2(local[:, 1], local[:, 0])
            facing = -np.sum(u[:, :2] * normals, axis=1) >= math.cos(math.radians(max_incidence_deg))
            ok = (bearing >= spec.angle_min) & (bearing <= spec.angle_max) & (dist < spec.range_max) & facing
            hits = caster.cast(T[:3, 3], u, spec.range_max).distance
            seen |= ok & (hits > dist - 0.02)
    return seen


def test_sim_counter_boundary_occupied(drive: Drive, mapped: tuple[OccupancyGrid2D, float]) -> None:
    """The boundary cells of the nearest counter that the lasers saw (not at grazing angles) are occupied."""
    grid, ms = mapped
    scene = drive.core.sim.scene
    start = drive.T_base[0][:2, 3]
    counter = nearest_counter(scene, start)
    pts, normals = edge_samples(counter)
    assert np.min(np.linalg.norm(pts - start, axis=1)) < 3.0
    seen = visible(drive, pts, normals)
    rows, cols, inside = grid.spec.cells_of(pts[seen])
    cells = set(zip(rows[inside].tolist(), cols[inside].tolist(), strict=True))
    occ = grid.occupied()
    share = np.mean([occ[c] for c in cells])
    print(f"\n{counter.name}: {share:.0%} of {len(cells)} visible boundary cells occupied; "
          f"{ms:.2f} ms per scan of {drive.core.laser_spec.num_rays} rays")
    assert len(cells) >= 10
    assert share >= 0.6


def test_sim_path_free_and_walls_seen(drive: Drive, mapped: tuple[OccupancyGrid2D, float]) -> None:
    """The cells the base drove through are free; the map has hits and plenty of known free space."""
    grid, _ = mapped
    rows, cols, inside = grid.spec.cells_of(np.array([T[:2, 3] for T in drive.T_base]))
    assert inside.all()
    free = grid.free()
    assert free[rows, cols].all(), np.count_nonzero(~free[rows, cols])
    assert grid.occupied().sum() > 100 and free.sum() > 1000
