"""The fast evaluation path: the same service cores composed in one process, lockstep.

Sim (DART), perception (any `Detector`: the oracle or the learned one), mapping (kiss-icp odometry,
occupancy, semantic map) and manipulation run here exactly as in their nodes, without the bus; the
planner drives them through the same `Executor` interface as over the bus. No algorithm exists twice.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

import numpy as np

from bus.motion import Motion
from iqa.evaluation.stack_settings import LocalMappingSettings
from services.manipulation.look import look_primitive
from services.manipulation.sequence import (
    TRAJECTORY_TOLERANCE,
    DoorState,
    Step,
    door_primitive,
    run_scan,
)
from services.manipulation.trajectory import Trajectory
from services.mapping.core import MappingCore, Scan, home_grids
from services.mapping.memory import MemorialMap
from services.mapping.places import PLACE_DECAY, PlaceEvidence
from services.perception.detector import make_detector
from services.perception.settings import DetectorSettings
from services.planner.episode import SETTLE_SECONDS
from services.planner.evidence import Observation, Recollection, objects_in
from services.planner.layout import HomeLayout
from services.sim_bridge.core import LASERS, JobResult, Readings, SimCore
from services.sim_bridge.settings import SimCoreSettings
from world.arrangement import Arrangement
from world.detection import CameraImages, Detector
from world.geometry import pose_xyz_yaw
from world.robot import BASE_LINK
from world.scene import Scene, scene_solids
from world.sensors import intrinsics, laser_angles
from world.vocabulary import CLASS_NAMES


class LocalStack:
    """Sim, perception, mapping and manipulation cores in one process; implements the planner's Executor."""

    def __init__(self, scene: Scene, sim_settings: SimCoreSettings | None = None,
                 mapping_settings: LocalMappingSettings | None = None, layout: HomeLayout | None = None,
                 detector: Detector | None = None) -> None:
        self.scene = scene
        self.detector = detector or make_detector(DetectorSettings())  # the perception service's default
        self.sim = SimCore(sim_settings or SimCoreSettings(), scene, None)
        self.mapping_settings = mapping_settings or LocalMappingSettings()
        robot = self.sim.sim.robot
        T_base_inv = np.linalg.inv(robot.frame_pose(BASE_LINK))
        mounts = {link: T_base_inv @ robot.frame_pose(link) for link in LASERS.values()}
        sem_spec, occ_spec = home_grids(self.mapping_settings, scene.room.size_x, scene.room.size_y)
        self.dock = pose_xyz_yaw(scene.dock.x, scene.dock.y, 0.0, scene.dock.yaw)
        self.mapping = MappingCore(self.mapping_settings, sem_spec, occ_spec, mounts, self.dock, scene_solids(scene))
        self.layout = layout or HomeLayout(scene)  # shared between stacks of one home: it caches door poses
        self.K = intrinsics(self.sim.camera_spec)
        self.angles = laser_angles(self.sim.laser_spec)
        self.memory: MemorialMap | None = None
        self.evidence: PlaceEvidence | None = None  # what the home's tasks looked at and found where
        self.doors: dict[str, DoorState] = {}

    # ------------------------------------------------------------------ tasks

    def load(self, arrangement: Arrangement | None) -> None:
        """Reset the world with an arrangement: robot at the dock, doors closed, time 0."""
        self.sim.reset(self.scene, arrangement)
        self.doors.clear()

    def use_memory(self, memory: MemorialMap | None, evidence: PlaceEvidence | None = None) -> None:
        """The home's memory the next tasks start from (None: no memory), with its place evidence (default:
        none yet, forgetting at PLACE_DECAY)."""
        self.memory = memory
        self.evidence = evidence if memory is None or evidence is not None else PlaceEvidence(
            tuple(r.name for r in self.scene.receptacles), len(CLASS_NAMES), PLACE_DECAY)

    def begin(self, task_id: str) -> float:
        """Fresh odometry and live maps at the dock, then a short settle so the first sensor data exists."""
        thesis = self.mapping_settings.memory.mode == "thesis"
        recalled = self.memorial() if thesis else None
        initial = recalled.probs if recalled is not None else None
        self.mapping.begin_task(self.dock, initial)
        t0 = self.sim.time
        self._run_until(lambda: self.sim.time >= t0 + SETTLE_SECONDS)
        return t0

    def found_in(self, looked: Iterable[str]) -> dict[str, list[int]]:
        """Per receptacle the task looked at, the classes of the confirmed objects standing in it."""
        return objects_in(self.observe(), [self.scene.receptacle(n) for n in looked])

    def finish(self, found: dict[str, list[int]] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The task's semantic map and coverage, folded into the memory if there is one; and into the place
        evidence, the receptacles the task looked at with the classes found there (`found_in`)."""
        probs, coverage = self.mapping.semantic.snapshot()
        if self.memory is not None:
            self.memory.add(probs, coverage)
        if self.evidence is not None:
            self.evidence.add_record(found)
        return probs, coverage

    # ------------------------------------------------------------------ stepping

    def _feed(self, r: Readings) -> None:
        """What the nodes do with each reading: odometry and occupancy from scans, detections into the map."""
        if r.scans is not None:
            scans = {LASERS[topic]: Scan(ranges, self.angles, self.sim.laser_spec.range_max)
                     for topic, ranges in r.scans.items()}
            self.mapping.add_scans(r.time, scans)
        if r.camera is not None:
            T_map_base = self.mapping.pose_at(r.time)
            if T_map_base is None:
                return
            robot = self.sim.sim.robot
            T_base_opt = np.linalg.inv(robot.frame_pose(BASE_LINK)) @ r.camera_pose
            T_map_opt = T_map_base @ T_base_opt
            images = CameraImages(r.camera.color, r.camera.depth, r.camera.labels)
            dets = self.detector.detect(images, self.K, T_map_opt)
            self.mapping.add_frame(r.time, dets, T_map_opt, r.camera.depth, self.K)

    def _run_until(self, done: Callable[[], bool], limit: float = 600.0) -> None:
        t_end = self.sim.time + limit
        while not done() and self.sim.time < t_end:
            self._feed(self.sim.step())

    def _command(self, start: Callable[[Callable[[JobResult], None]], None]) -> JobResult:
        """Start a controller command and step the world until it reports."""
        out: list[JobResult] = []
        start(out.append)
        self._run_until(lambda: bool(out))
        return out[0] if out else JobResult(False, "timed out", self.sim.time)

    # ------------------------------------------------------------------ the planner's Executor

    def base_pose(self) -> tuple[float, float, float]:
        """The base pose the robot believes (odometry)."""
        est = self.mapping.estimate
        if est is None:
            return self.scene.dock.x, self.scene.dock.y, self.scene.dock.yaw
        return est.pose2d

    def occupancy(self) -> tuple[object, np.ndarray]:
        """The live occupancy grid: spec and occupied cells."""
        occ = self.mapping.occupancy
        return occ.spec, occ.occupied(self.mapping_settings.occupancy.occupied_threshold)

    def navigate(self, waypoints: list[tuple[float, float, float]]) -> Motion:
        """Follow a path with the base controller."""
        r = self._command(lambda done: self.sim.follow_path(np.array(waypoints), 0.5, 1.5, done))
        return Motion(r.success, r.message, r.end_time, r.values.get("distance", 0.0), r.values.get("turned", 0.0))

    def arm(self, primitive: str, container: str = "", max_angle: float = 0.0) -> Motion:
        """Scan, home, open (no wider than `max_angle` if positive) or close, through the manipulation sequences."""
        driver = _SimDriver(self)
        if primitive in ("open", "close"):
            res = door_primitive(driver, self.scene, container, primitive == "close", self.base_pose(),
                                 self.sim.sim.robot.arm_positions(), self.doors, self.sim.time, max_angle)
        elif primitive == "look":
            res = look_primitive(driver, self.scene, container, self.base_pose(), self.sim.sim.robot.arm_positions(),
                                 self.doors, self.sim.time)
        else:
            res = run_scan(driver, primitive.removeprefix("scan_"))
        return Motion(res.success, res.message, res.end_time, door_angle=float(res.door_angle or 0.0))

    def observe(self) -> Observation:
        """This task's evidence."""
        sem = self.mapping.semantic
        return Observation(sem.spec, sem.coverage.copy(), sem.probs, tuple(sem.tracks()), sem.settings.xy_margin)

    def memorial(self) -> Recollection | None:
        """The memorial map the task starts from (None without memory, with λ = 1, or before any task)."""
        m = self.memory
        if m is None or m.n == 0 or m.lam >= 1.0:
            return None
        return Recollection(m.value(), m.n)

    def places(self) -> PlaceEvidence | None:
        """The home's place evidence (None without memory)."""
        return self.evidence

    def approach_pose(self, container: str) -> tuple[float, float, float] | None:
        """Where the base stands to open a container's door (None: no pose opens it)."""
        return self.layout.approach_pose(container)


class _SimDriver:
    """The manipulation driver on the in-process sim core."""

    def __init__(self, stack: LocalStack) -> None:
        self.s = stack

    def _step(self, r: JobResult) -> Step:
        return Step(r.success, r.message, r.end_time, r.values.get("door_angle"))

    def trajectory(self, traj: Trajectory) -> Step:
        return self._step(self.s._command(lambda done: self.s.sim.follow_trajectory(
            traj.names, traj.times, traj.positions, TRAJECTORY_TOLERANCE, done)))

    def gripper(self, opening: float) -> Step:
        return self._step(self.s._command(lambda done: self.s.sim.move_gripper(opening, done)))

    def grasp(self, container: str) -> Step:
        return self._step(self.s.sim.grasp_door(container))

    def release(self) -> Step:
        return self._step(self.s.sim.release_door())

    def arm_positions(self) -> np.ndarray:
        return self.s.sim.sim.robot.arm_positions()


def class_names() -> tuple[str, ...]:
    """The vocabulary (for reports)."""
    return CLASS_NAMES


def yaw_error(a: float, b: float) -> float:
    """Absolute angle difference."""
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)
