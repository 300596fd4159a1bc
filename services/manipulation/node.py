"""The manipulation node: arm primitives (scan poses, home, open and close doors) on the bridge's controllers."""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from bus.admission import Refusals, StampGate
from bus.node import publish_state
from bus.posetrack import PoseTracker
from bus.rosmsg import header, time_msg, to_seconds
from bus.session import Bus, BusError
from schemas import registry
from schemas.registry import ServiceName, TopicName
from schemas.types import new
from services.manipulation.door_memory import DoorMemory
from services.manipulation.look import look_primitive
from services.manipulation.sequence import (
    TRAJECTORY_TOLERANCE,
    PrimitiveResult,
    Step,
    door_primitive,
    run_scan,
)
from services.manipulation.settings import ManipulationSettings
from services.manipulation.trajectory import Trajectory
from world.robot import ARM_JOINTS
from world.scene import load_scene

log = logging.getLogger(__name__)
SCANS = ("scan_forward", "scan_up", "scan_down", "scan_left", "scan_right", "scan_over", "home", "tuck")
PRIMITIVES = (*SCANS, "look", "open", "close")
NOT_READY = PrimitiveResult(False, "no odometry up to the latest /clock, or no joint states yet", 0.0)


def trajectory_msg(traj: Trajectory) -> Any:
    """trajectory_msgs/JointTrajectory of a planned trajectory."""
    points = []
    for t, q in zip(traj.times, traj.positions, strict=True):
        sec = int(t)
        points.append(new(registry.JOINT_TRAJECTORY_POINT, positions=np.asarray(q, dtype=float),
                          velocities=np.zeros(0), accelerations=np.zeros(0), effort=np.zeros(0),
                          time_from_start=new("builtin_interfaces/msg/Duration", sec=sec,
                                              nanosec=int(round((t - sec) * 1e9)))))
    return new(registry.JOINT_TRAJECTORY, header=header(0.0, ""), joint_names=list(traj.names), points=points)


class BusDriver:
    """The ArmDriver on the bridge's services."""

    def __init__(self, bus: Bus, timeout: float, joints_at: Callable[[float | None], np.ndarray | None]) -> None:
        self.bus, self.timeout, self.joints_at = bus, timeout, joints_at
        self.last_end: float | None = None  # sim time the last command ended (None: none yet in this primitive)

    def _call(self, service: str, req: Any) -> Step:
        try:
            r = self.bus.call(service, req, self.timeout)
        except BusError as exc:
            return Step(False, str(exc), 0.0)
        self.last_end = to_seconds(r.end_time)
        return Step(bool(r.success), r.message, self.last_end, getattr(r, "door_angle", None))

    def trajectory(self, traj: Trajectory) -> Step:
        req = new(f"{registry.FOLLOW_JOINT_TRAJECTORY}_Request", trajectory=trajectory_msg(traj),
                  goal_tolerance=TRAJECTORY_TOLERANCE)
        return self._call(ServiceName.FOLLOW_JOINT_TRAJECTORY, req)

    def gripper(self, opening: float) -> Step:
        return self._call(ServiceName.GRIPPER_COMMAND, new(f"{registry.SET_GRIPPER}_Request", opening=float(opening)))

    def grasp(self, container: str) -> Step:
        request = new(f"{registry.DOOR_GRASP}_Request", container=container, grasp=True)
        return self._call(ServiceName.DOOR_GRASP, request)

    def release(self) -> Step:
        return self._call(ServiceName.DOOR_GRASP, new(f"{registry.DOOR_GRASP}_Request", container="", grasp=False))

    def arm_positions(self) -> np.ndarray | None:
        return self.joints_at(self.last_end)


class ManipulationNode:
    """Serves manipulation/primitive; knows the base pose from odometry and the arm from joint states."""

    def __init__(self, bus: Bus, settings: ManipulationSettings) -> None:
        self.bus, self.settings = bus, settings
        self.scene = load_scene(settings.home_file)
        self.gate = StampGate(settings.bus.max_stamp_lead_s)
        self.refused = Refusals(log)
        self.poses = PoseTracker(on_restart=self._new_task, gate=self.gate)
        self.arm_q: np.ndarray | None = None
        self.arm_t = -math.inf
        self.arm_arrived = threading.Condition()
        self.memory = DoorMemory(settings.door_file)
        self.driver = BusDriver(bus, settings.command_timeout, self._arm_at)
        bus.subscribe(TopicName.ODOM, lambda s: self.poses.on_odom(s.msg))
        bus.subscribe(TopicName.TF, lambda s: self.poses.on_tf(s.msg))
        bus.subscribe(TopicName.CLOCK, self._on_clock)
        bus.subscribe(TopicName.JOINT_STATES, self._on_joints)
        bus.serve(ServiceName.ARM_PRIMITIVE, self._on_primitive)

    def _on_clock(self, sample: Any) -> None:
        t = to_seconds(sample.msg.clock)
        self.gate.on_clock(t)
        self.memory.on_clock(t)

    def _new_task(self) -> None:
        """A task starts at the dock with every door closed: forget the doors of the last one."""
        self.memory.forget(self.gate.clock or 0.0)

    def _on_joints(self, sample: Any) -> None:
        names = list(sample.msg.name)
        pos = np.asarray(sample.msg.position, dtype=float)
        if len(pos) != len(names) or not all(n in names for n in ARM_JOINTS):
            self.refused.add("joint_states: names and positions do not match the arm")
            return
        q = np.array([pos[names.index(n)] for n in ARM_JOINTS])
        t = to_seconds(sample.msg.header.stamp)
        if not np.isfinite(q).all() or self.gate.refusal(t) is not None:
            self.refused.add("joint_states: positions not finite, or a bad stamp")
            return
        with self.arm_arrived:
            self.arm_q, self.arm_t = q, t
            self.arm_arrived.notify_all()

    def _arm_at(self, t: float | None) -> np.ndarray | None:
        """The arm's joint angles as of sim time t (default: the latest /clock), waiting for the joint states of
        that moment so that a plan starts from the same angles however fast they came (the latest known after
        `pose_timeout`)."""
        t = self.gate.clock if t is None else t
        with self.arm_arrived:
            if t is not None:
                self.arm_arrived.wait_for(lambda: self.arm_t >= t - self.settings.joint_period + 1e-6,
                                          self.settings.pose_timeout)
            return self.arm_q

    def _on_primitive(self, req: Any) -> Any:
        self.driver.last_end = None
        if req.primitive in SCANS:
            res = run_scan(self.driver, req.primitive.removeprefix("scan_"))
        elif req.primitive == "look":
            res = self._look(req.container)
        elif req.primitive in ("open", "close"):
            if not math.isfinite(req.max_angle):
                raise ValueError(f"max_angle must be finite, got {req.max_angle}")
            res = self._door(req.primitive, req.container, float(req.max_angle))
        else:
            known = ", ".join(PRIMITIVES)
            raise ValueError(f"unknown primitive {req.primitive[:40]!r}; known: {known}")
        if not res.success:
            log.warning("%s %s: %s", req.primitive, req.container, res.message)
        return new(f"{registry.ARM_PRIMITIVE}_Response", success=res.success, message=res.message,
                   end_time=time_msg(res.end_time), door_angle=float(res.door_angle or 0.0))

    def _base_now(self) -> tuple[float, float, float] | None:
        """The base pose at the last scan before the latest /clock (the same pose however fast odometry came)."""
        clock = self.gate.clock
        if clock is not None and not self.poses.wait_until(clock - self.settings.laser_period + 1e-6,
                                                           self.settings.pose_timeout):
            return None
        return self.poses.latest_planar()

    def _look(self, receptacle: str) -> PrimitiveResult:
        if receptacle not in {r.name for r in self.scene.receptacles}:
            names = ", ".join(r.name for r in self.scene.receptacles)
            raise ValueError(f"no receptacle {receptacle[:40]!r} to look at; known: {names}")
        base, q_arm = self._base_now(), self._arm_at(None)
        if base is None or q_arm is None:
            return NOT_READY
        return look_primitive(self.driver, self.scene, receptacle, base, q_arm, self.memory.doors,
                              self.gate.clock or 0.0)

    def _door(self, primitive: str, container: str, max_angle: float) -> PrimitiveResult:
        base, q_arm = self._base_now(), self._arm_at(None)
        if base is None or q_arm is None:
            return NOT_READY
        if container not in {c.name for c in self.scene.containers}:
            names = ", ".join(c.name for c in self.scene.containers)
            raise ValueError(f"no container {container!r} with a door; known: {names}")
        result = door_primitive(self.driver, self.scene, container, primitive == "close", base, q_arm,
                                self.memory.doors, 0.0, max_angle)
        self.memory.keep(max(result.end_time, self.gate.clock or 0.0))
        return result


def setup(settings: ManipulationSettings):
    """The node setup for `bus.node.run_node`."""

    def run(bus: Bus, stop: threading.Event) -> None:
        ManipulationNode(bus, settings)
        publish_state(bus, "ready", "arm primitives: " + ", ".join(PRIMITIVES))

    return run
