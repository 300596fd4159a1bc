"""Laser odometry and occupancy mapping along a drive of about 6 m with several turns in the default kitchen.

Drives the base in the sim, records both scans at 10 Hz with the true poses, then runs
LaserOdometry (started at the dock pose) and compares its map pose with the sim's truth:
final, max and RMS position and yaw errors, and ms per scan pair; then the same with a fix
against the layout's outlines after every scan pair (services/mapping/localise.py) and its ms
per fix. Also integrates every scan at the true laser poses into a 5 cm occupancy grid and
reports ms per scan.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from dataclasses import dataclass

import numpy as np
from common import command_line, machine

from services.mapping.localise import LayoutLocaliser, LocalisationSettings
from services.mapping.occupancy import OccupancyGrid2D
from services.mapping.odometry import LaserOdometry, OdometrySettings, se2_matrix, se2_of
from services.sim_bridge.core import LASERS, SimCore
from services.sim_bridge.settings import SimBridgeSettings
from world.arrangement import sample_arrangement
from world.grid import GridSpec
from world.robot import BASE_LINK, ROBOT_RADIUS
from world.scene import Scene, box_corners_xy, load_scene, scene_solids
from world.sensors import laser_angles

# (x, y) in the default scene: along the counters and back, down the left of the table, along the bottom
ROUTE_XY = ((2.5, 3.25), (1.45, 3.0), (1.45, 1.0), (1.75, 0.7), (3.3, 0.7))
CLEARANCE = 0.05  # m between the base's circle and any footprint
ARM_AHEAD = 0.75  # m from the base centre to the tool in the home pose, straight ahead


@dataclass
class Recording:
    """Scans at 10 Hz with sim time, true base and laser poses."""

    times: list[float]
    scans: list[dict[str, np.ndarray]]
    T_base: list[np.ndarray]
    T_lasers: list[dict[str, np.ndarray]]
    outcome: str
    sim_wall_s: float


def waypoints(scene: Scene) -> np.ndarray:
    """(x, y, yaw) waypoints of the route, each yaw along the leg that reaches it."""
    pts = np.vstack([[scene.dock.x, scene.dock.y], ROUTE_XY])
    d = np.diff(pts, axis=0)
    return np.column_stack([pts[1:], np.arctan2(d[:, 1], d[:, 0])])


def blocked(scene: Scene, xy: np.ndarray, margin: float) -> np.ndarray:
    """Which points come within margin of a footprint or a wall."""
    out = np.zeros(len(xy), dtype=bool)
    for b in [*scene.furniture, *scene.containers]:
        corners = box_corners_xy(b.center, b.size, b.yaw)
        lo, hi = corners.min(axis=0) - margin, corners.max(axis=0) + margin
        out |= np.all((xy > lo) & (xy < hi), axis=1)
    room = np.array([scene.room.size_x, scene.room.size_y])
    return out | ~np.all((xy > margin) & (xy < room - margin), axis=1)


def turn_yaws(start: float, end: float, n: int = 30) -> np.ndarray:
    """Yaws swept by an in-place turn the short way round."""
    return start + np.linspace(0.0, 1.0, n) * wrap(end - start)


def check_route(scene: Scene, path: np.ndarray) -> None:
    """Refuse a route whose base or forward-reaching arm (on the legs and in the turns) would touch the scene."""
    pts = np.vstack([[scene.dock.x, scene.dock.y], path[:, :2]])
    yaws = np.concatenate([[scene.dock.yaw], path[:, 2]])
    for i, (a, b) in enumerate(zip(pts[:-1], pts[1:], strict=True)):
        seg = a + np.linspace(0, 1, 100)[:, None] * (b - a)
        tips = [seg + ARM_AHEAD * np.array([math.cos(yaws[i + 1]), math.sin(yaws[i + 1])])]
        sweep = turn_yaws(yaws[i], yaws[i + 1])
        tips.append(a + ARM_AHEAD * np.column_stack([np.cos(sweep), np.sin(sweep)]))
        if blocked(scene, seg, ROBOT_RADIUS + CLEARANCE).any() or blocked(scene, np.vstack(tips), CLEARANCE).any():
            raise SystemExit(f"route leg {a} -> {b} is not clear of the scene")


def record(speed: float) -> tuple[SimCore, Recording]:
    """Drive the route, keeping every scan reading with the true poses."""
    settings = SimBridgeSettings()
    scene = load_scene(settings.scene_file)
    core = SimCore(settings, scene, sample_arrangement(scene, 0))
    path = waypoints(scene)
    check_route(scene, path)
    done: list = []
    core.follow_path(path, speed, 0.6, done.append)
    rec = Recording([], [], [], [], "", 0.0)
    t0 = time.perf_counter()
    while not done and core.time < 120.0:
        r = core.step()
        if r.scans is not None:
            rec.times.append(r.time)
            rec.scans.append(r.scans)
            rec.T_base.append(core.sim.robot.frame_pose(BASE_LINK))
            rec.T_lasers.append({k: core.sim.robot.frame_pose(link) for k, link in LASERS.items()})
    rec.sim_wall_s = time.perf_counter() - t0
    rec.outcome = done[0].message if done else "timed out"
    return core, rec


def path_length(T_base: list[np.ndarray]) -> float:
    """Length of the true path (m)."""
    xy = np.array([T[:2, 3] for T in T_base])
    return float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)))


def wrap(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def mounts_of(rec: Recording) -> dict[str, np.ndarray]:
    """T_base_laser of each laser, from the first recorded poses."""
    T_bw = np.linalg.inv(rec.T_base[0])
    return {k: T_bw @ T for k, T in rec.T_lasers[0].items()}


def run_odometry(core: SimCore, rec: Recording, settings: OdometrySettings,
                 localiser: LayoutLocaliser | None = None) -> dict[str, float]:
    """Errors of the odometry's map pose against the truth (fixed against the layout after every scan pair if
    a localiser is given), and its cost per scan pair and per fix."""
    dock = core.sim.scene.dock
    odo = LaserOdometry(settings, mounts_of(rec), se2_matrix(dock.x, dock.y, dock.yaw))
    spec = core.laser_spec
    pos, yaw, cost, fix_cost, refused = [], [], [], [], 0
    for t, scans, T_true in zip(rec.times, rec.scans, rec.T_base, strict=True):
        t0 = time.perf_counter()
        est = odo.add_scans(t, {k: (r, spec) for k, r in scans.items()})
        cost.append(time.perf_counter() - t0)
        if localiser is not None:
            t0 = time.perf_counter()
            refused += localiser.fix(odo) is None
            fix_cost.append(time.perf_counter() - t0)
            est = odo.last or est
        x, y, a = est.pose2d
        tx, ty, ta = se2_of(T_true)
        pos.append(math.hypot(x - tx, y - ty))
        yaw.append(abs(wrap(a - ta)))
    return {
        "final_position_mm": 1e3 * pos[-1], "max_position_mm": 1e3 * max(pos),
        "rms_position_mm": 1e3 * math.sqrt(statistics.fmean(e * e for e in pos)),
        "final_yaw_deg": math.degrees(yaw[-1]), "max_yaw_deg": math.degrees(max(yaw)),
        "rms_yaw_deg": math.degrees(math.sqrt(statistics.fmean(e * e for e in yaw))),
        "ms_per_scan_pair_mean": 1e3 * statistics.fmean(cost), "ms_per_scan_pair_median": 1e3 * statistics.median(cost),
        "points_per_frame": est.num_points,
        **({"ms_per_fix_mean": 1e3 * statistics.fmean(fix_cost), "ms_per_fix_median": 1e3 * statistics.median(fix_cost),
            "fixes_refused": refused} if fix_cost else {}),
    }


def run_occupancy(core: SimCore, rec: Recording, resolution: float) -> dict[str, float]:
    """Cost of integrating every scan at its true laser pose into a grid over the room."""
    room = core.sim.scene.room
    t = room.wall_thickness
    grid = OccupancyGrid2D(GridSpec.covering(-t, -t, room.size_x + t, room.size_y + t, resolution))
    spec = core.laser_spec
    angles = laser_angles(spec)
    cost = []
    for scans, poses in zip(rec.scans, rec.T_lasers, strict=True):
        for k, r in scans.items():
            t0 = time.perf_counter()
            grid.integrate(poses[k], r, angles, spec.range_max)
            cost.append(time.perf_counter() - t0)
    return {
        "grid": f"{grid.spec.width}x{grid.spec.height} at {resolution} m", "rays_per_scan": spec.num_rays,
        "ms_per_scan_median": 1e3 * statistics.median(cost), "ms_per_scan_mean": 1e3 * statistics.fmean(cost),
        "occupied_cells": int(grid.occupied().sum()), "free_cells": int(grid.free().sum()),
        "unknown_cells": int(grid.unknown().sum()),
    }


def main() -> None:
    """Parse arguments, drive, measure, print."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speed", type=float, default=0.3, help="max linear speed (m/s)")
    parser.add_argument("--voxel", type=float, default=OdometrySettings().voxel_size, help="kiss-icp voxel (m)")
    parser.add_argument("--resolution", type=float, default=0.05, help="occupancy cell size (m)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    core, rec = record(args.speed)
    report = {
        "command": command_line(), "machine": machine(("numpy", "kiss-icp", "dartpy", "trimesh", "embreex")),
        "drive": {"outcome": rec.outcome, "scan_pairs": len(rec.times), "sim_s": round(rec.times[-1], 2),
                  "path_m": round(path_length(rec.T_base), 3), "sim_wall_s": round(rec.sim_wall_s, 2),
                  "speed": args.speed},
        "odometry": run_odometry(core, rec, OdometrySettings(voxel_size=args.voxel)),
        "odometry_fixed_to_layout": run_odometry(core, rec, OdometrySettings(voxel_size=args.voxel),
                                                 LayoutLocaliser.at_lasers(scene_solids(core.sim.scene),
                                                                           mounts_of(rec), LocalisationSettings())),
        "occupancy": run_occupancy(core, rec, args.resolution),
    }
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"command: {report['command']}\nmachine: {report['machine']}\ndrive: {report['drive']}")
    for section in ("odometry", "odometry_fixed_to_layout", "occupancy"):
        print(f"{section}:")
        for key, value in report[section].items():
            print(f"  {key:<26} {value:.3f}" if isinstance(value, float) else f"  {key:<26} {value}")


if __name__ == "__main__":
    main()
