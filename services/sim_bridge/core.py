"""The simulation core: a DART world stepped at a fixed rate, its sensors and its controllers.

Pure of I/O: commands come in as method calls, results go out through callbacks, sensor
readings come out of `step()`. The node around it does the Zenoh side.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import dartpy as dart
import numpy as np

from schemas.registry import TopicName
from services.sim_bridge.controllers import GripperMover, Outcome, PathFollower, TrajectoryFollower
from services.sim_bridge.raycast import BatchRaycaster
from services.sim_bridge.sensors import render_rgbd, simulate_scan
from services.sim_bridge.settings import SimCoreSettings
from services.sim_bridge.world import SimWorld, build_world
from world.arrangement import Arrangement
from world.robot import (
    ARM_JOINTS,
    ARM_TUCK,
    BASE_JOINT,
    CAMERA_OPTICAL_FRAME,
    EE_LINK,
    FINGER_JOINTS,
    LASER_FRONT_LINK,
    LASER_REAR_LINK,
    ODOM_LINK,
    WHEEL_JOINTS,
)
from world.scene import Scene
from world.sensors import CameraFrame

log = logging.getLogger(__name__)

LASERS = {TopicName.SCAN_FRONT: LASER_FRONT_LINK, TopicName.SCAN_REAR: LASER_REAR_LINK}
DOOR_EPS = 1e-4  # rad: door motion below this does not rebuild the ray caster
# Bounds of a command: far beyond any real one, so that hostile values get a clear refusal, not a hang.
MAX_POINTS = 10_000  # waypoints of a path, points of a trajectory
MAX_COORD = 1_000.0  # m from the origin
MAX_SPEED = 10.0  # m/s, rad/s
MAX_DURATION = 600.0  # s of a trajectory


@dataclass
class JobResult:
    """How a command ended, at which sim time, with command-specific values."""

    success: bool
    message: str
    end_time: float
    values: dict[str, Any] = field(default_factory=dict)


Done = Callable[[JobResult], None]


@dataclass
class Job:
    """A running command on one channel (base, arm or gripper) and who to tell when it ends."""

    controller: Any
    done: Done


@dataclass
class Readings:
    """What is due for publishing after a step (None: not due)."""

    time: float
    scans: dict[str, np.ndarray] | None = None
    camera: CameraFrame | None = None
    camera_pose: np.ndarray | None = None
    joints: bool = False
    clock: bool = False
    truth: bool = False


class Schedule:
    """Fires at a fixed rate of sim time."""

    def __init__(self, rate_hz: float) -> None:
        self.period = 1.0 / rate_hz
        self.next = 0.0

    def due(self, t: float) -> bool:
        """True once per period; call with the current sim time."""
        if t + 1e-9 < self.next:
            return False
        self.next = (math.floor(t / self.period + 1e-9) + 1) * self.period
        return True


class SimCore:
    """The simulated robot in its scene; `settings` is the core's plain model (it reads no environment)."""

    def __init__(self, settings: SimCoreSettings, scene: Scene, arrangement: Arrangement | None) -> None:
        self.settings = settings
        self.dt = 1.0 / settings.physics_hz
        self.laser_spec = settings.laser.spec()
        self.camera_spec = settings.camera.spec()
        self.jobs: dict[str, Job] = {}
        self.grasp: tuple[str, Any] | None = None
        self.sim: SimWorld
        self.reset(scene, arrangement)

    # ------------------------------------------------------------------ world

    @property
    def time(self) -> float:
        """Sim time in seconds."""
        return float(self.sim.world.getTime())

    def reset(self, scene: Scene, arrangement: Arrangement | None) -> None:
        """Load a scene and an arrangement; robot at the dock, arm home, doors closed, time 0."""
        for channel in list(self.jobs):
            self._finish(channel, Outcome(False, "cancelled by a reset"))
        self.grasp = None
        self.sim = build_world(scene, arrangement, self.dt)
        self.sim.robot.set_arm_positions(np.array(ARM_TUCK))
        self.sim.robot.set_finger_positions(np.full(len(FINGER_JOINTS), 0.04))
        self.caster = BatchRaycaster(self.sim.solids())
        self._door_angles = self.sim.door_angles()
        self.rng = np.random.default_rng(self.settings.noise_seed)
        s = self.settings
        self.schedules = {
            "laser": Schedule(s.laser.rate_hz), "camera": Schedule(s.camera.rate_hz),
            "joints": Schedule(s.joint_state_hz), "clock": Schedule(s.clock_hz), "truth": Schedule(s.truth_hz),
        }

    @property
    def busy(self) -> bool:
        """Whether any command is running."""
        return bool(self.jobs)

    # ------------------------------------------------------------------ stepping

    def step(self) -> Readings:
        """One physics step with the controllers; returns the sensor readings now due."""
        skeleton = self.sim.robot.skeleton
        before = skeleton.getPositions(), skeleton.getVelocities()
        self._run_controllers()
        self.sim.robot.apply_commands()
        self.sim.world.step()
        if not np.isfinite(skeleton.getPositions()).all():
            self._recover(*before)
        self._check_jobs()
        return self._readings()

    def _recover(self, q: np.ndarray, dq: np.ndarray) -> None:
        """The robot's state went non-finite: put it back where it was, at rest, and fail what was running."""
        running = ", ".join(f"{c} ({type(j.controller).__name__})" for c, j in self.jobs.items()) or "nothing"
        log.error("physics diverged at t=%.3f s (non-finite joint state) while running %s; robot restored to its "
                  "last finite state", self.time, running)
        robot = self.sim.robot
        robot.skeleton.setPositions(q)
        robot.skeleton.setVelocities(np.zeros_like(dq))
        robot.command_arm_positions(robot.arm_positions())
        robot.command_finger_positions(robot.finger_positions())
        for channel in list(self.jobs):
            self._finish(channel, Outcome(False, "physics diverged (non-finite joint state); robot stopped"))

    def _run_controllers(self) -> None:
        robot, dt = self.sim.robot, self.dt
        base = self.jobs.get("base")
        if base is not None:
            robot.set_base_velocity(*base.controller.command(*robot.base_pose(), dt))
        else:
            robot.set_base_velocity(0.0, 0.0)
        arm = self.jobs.get("arm")
        if arm is not None:
            robot.command_arm_positions(arm.controller.command(robot.arm_positions(), dt))
        grip = self.jobs.get("gripper")
        if grip is not None:
            target = grip.controller.command(float(np.mean(robot.finger_positions())), dt)
            robot.command_finger_positions(np.full(len(FINGER_JOINTS), target))

    def _check_jobs(self) -> None:
        for channel, job in list(self.jobs.items()):
            if job.controller.outcome is not None:
                self._finish(channel, job.controller.outcome)

    def _finish(self, channel: str, outcome: Outcome) -> None:
        job = self.jobs.pop(channel)
        values = self._job_values(channel, job)
        if channel == "base":
            self.sim.robot.set_base_velocity(0.0, 0.0)
        job.done(JobResult(outcome.success, outcome.message, self.time, values))

    def _job_values(self, channel: str, job: Job) -> dict[str, Any]:
        robot = self.sim.robot
        if channel == "base":
            return {"distance": job.controller.distance, "turned": job.controller.turned}
        if channel == "arm":
            return {"positions": robot.arm_positions()}
        return {"opening": float(np.mean(robot.finger_positions()))}

    def _readings(self) -> Readings:
        t, sch = self.time, self.schedules
        out = Readings(t, joints=sch["joints"].due(t), clock=sch["clock"].due(t), truth=sch["truth"].due(t))
        want_scan, want_camera = sch["laser"].due(t), sch["camera"].due(t)
        if want_scan or want_camera:
            self._refresh_caster()
        if want_scan:
            out.scans = {
                topic: simulate_scan(self.caster, self.sim.robot.frame_pose(link), self.laser_spec, self.rng)
                for topic, link in LASERS.items()
            }
        if want_camera:
            out.camera_pose = self.sim.robot.frame_pose(CAMERA_OPTICAL_FRAME)
            out.camera = render_rgbd(self.caster, None, out.camera_pose, self.camera_spec)
        return out

    def _refresh_caster(self) -> None:
        angles = self.sim.door_angles()
        if any(abs(angles[n] - self._door_angles[n]) > DOOR_EPS for n in angles):
            self._door_angles = angles
            self.caster.update(self.sim.solids())

    # ------------------------------------------------------------------ commands

    def _start(self, channel: str, controller: Any, done: Done) -> None:
        if channel in self.jobs:
            self._finish(channel, Outcome(False, "preempted by a new command"))
        self.jobs[channel] = Job(controller, done)

    def follow_path(self, waypoints: np.ndarray, max_linear: float, max_angular: float, done: Done) -> None:
        """Drive the base through (x, y, yaw) waypoints in the map frame (the world of the simulation)."""
        path = np.asarray(waypoints, dtype=float).reshape(-1, 3)
        if not 0 < len(path) <= MAX_POINTS or not np.isfinite(path).all() or np.abs(path[:, :2]).max() > MAX_COORD:
            raise ValueError(f"a path needs 1..{MAX_POINTS} finite waypoints within {MAX_COORD:g} m")
        if not (math.isfinite(max_linear) and math.isfinite(max_angular)) or max(max_linear, max_angular) > MAX_SPEED:
            raise ValueError(f"speed limits must be finite and at most {MAX_SPEED:g} (0 = default)")
        x, y, _ = self.sim.robot.base_pose()
        pts = np.vstack([[x, y], path[:, :2]])
        length = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
        vmax = max_linear if max_linear > 0 else 0.5
        wmax = max_angular if max_angular > 0 else 1.5
        timeout = 3.0 * length / vmax + 2.0 * math.pi * len(path) / wmax + 5.0
        self._start("base", PathFollower(path, vmax, wmax, timeout=timeout), done)

    def follow_trajectory(self, names: list[str], times: np.ndarray, positions: np.ndarray,
                          tolerance: float, done: Done) -> None:
        """Execute an arm trajectory given by joint names, times from start and positions."""
        times, positions = np.asarray(times, dtype=float), np.asarray(positions, dtype=float)
        if not 0 < len(times) <= MAX_POINTS or not (np.isfinite(times).all() and np.isfinite(positions).all()):
            raise ValueError(f"a trajectory needs 1..{MAX_POINTS} points with finite times and positions")
        if times[0] < 0 or times.max() > MAX_DURATION:
            raise ValueError(f"trajectory times must lie in [0, {MAX_DURATION:g}] s")
        if not math.isfinite(tolerance) or tolerance < 0:
            raise ValueError(f"goal tolerance must be finite and >= 0, got {tolerance}")
        if sorted(names) != sorted(ARM_JOINTS):
            raise ValueError(f"trajectory must name exactly the arm joints {list(ARM_JOINTS)}, got {names}")
        order = [names.index(n) for n in ARM_JOINTS]
        q = np.asarray(positions, dtype=float)[:, order]
        follower = TrajectoryFollower(times, q, self.sim.robot.arm_positions(), tolerance or 0.01)
        self._start("arm", follower, done)

    def move_gripper(self, opening: float, done: Done) -> None:
        """Move both fingers to an opening (m per finger)."""
        lo, hi = 0.0, float(self.sim.robot.finger_joints[0].getPositionUpperLimit(0))
        if not (math.isfinite(opening) and lo <= opening <= hi):
            raise ValueError(f"opening {opening} outside {lo}..{hi} m")
        self._start("gripper", GripperMover(opening), done)

    def grasp_door(self, container: str) -> JobResult:
        """Attach the gripper to a door's handle if the tool is within reach of it."""
        if container not in self.sim.hinges:
            raise ValueError(f"no container {container[:40]!r}; known: {', '.join(sorted(self.sim.hinges))}")
        if self.grasp is not None:
            return JobResult(False, f"already holding the {self.grasp[0]} door", self.time)
        tool = self.sim.robot.frame_pose(EE_LINK)[:3, 3]
        handle = self.sim.door_handle_pose(container)[:3, 3]
        gap = float(np.linalg.norm(tool - handle))
        angle = self.sim.door_angles()[container]
        if gap > self.settings.grasp_radius:
            return JobResult(False, f"handle of {container} out of reach: tool is {gap:.3f} m from it "
                             f"(max {self.settings.grasp_radius:.3f})", self.time, {"door_angle": angle})
        ee = self.sim.robot.skeleton.getBodyNode(EE_LINK)
        door = self.sim.world.getSkeleton(f"door:{container}").getBodyNode(0)
        constraint = dart.constraint.WeldJointConstraint(ee, door)
        self.sim.world.getConstraintSolver().addConstraint(constraint)
        self.grasp = (container, constraint)
        return JobResult(True, f"holding the {container} door handle ({gap:.3f} m)", self.time,
                         {"door_angle": angle})

    def release_door(self) -> JobResult:
        """Let go of the door handle being held."""
        if self.grasp is None:
            return JobResult(False, "not holding any door", self.time)
        name, constraint = self.grasp
        self.sim.world.getConstraintSolver().removeConstraint(constraint)
        self.grasp = None
        return JobResult(True, f"released the {name} door", self.time, {"door_angle": self.sim.door_angles()[name]})

    # ------------------------------------------------------------------ state for messages

    def joint_state(self) -> tuple[list[str], np.ndarray, np.ndarray]:
        """Names, positions and velocities of the arm, finger and wheel joints."""
        skel = self.sim.robot.skeleton
        names = [*ARM_JOINTS, *FINGER_JOINTS, *WHEEL_JOINTS]
        joints = [skel.getJoint(n) for n in names]
        return names, np.array([j.getPosition(0) for j in joints]), np.array([j.getVelocity(0) for j in joints])

    def link_transforms(self, moving: bool) -> list[tuple[str, str, np.ndarray]]:
        """(parent, child, T_parent_child) of the robot's links below base_link, moving or fixed ones."""
        out = []
        for node in self.sim.robot.skeleton.getBodyNodes():
            joint = node.getParentJoint()
            parent = node.getParentBodyNode()
            if parent is None or joint.getName() == BASE_JOINT or parent.getName() == ODOM_LINK:
                continue
            if (joint.getNumDofs() > 0) != moving:
                continue
            T = np.linalg.inv(parent.getWorldTransform().matrix()) @ node.getWorldTransform().matrix()
            out.append((parent.getName(), node.getName(), T))
        return out
