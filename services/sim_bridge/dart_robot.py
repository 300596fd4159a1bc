"""The robot URDF in a DART world: actuators, collision flags and small state helpers.

DART resets joint commands after every `world.step()`, so call `DartRobot.apply_commands()` (or use
`DartRobot.step()`) before each step: the command methods only store their targets, and it applies the
stored base velocity and the arm and finger position loops, all in one vector.

DART's own joint velocity limits are switched off on the SERVO joints: with them on, a SERVO joint that
reaches its lower velocity limit keeps moving at that limit whatever the command (a runaway). The URDF
velocity limits are applied instead by saturating the position loop's velocity command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import dartpy as dart
import numpy as np

from world.robot import (
    ARM_JOINTS,
    BASE_JOINT,
    CASTER_LINKS,
    FINGER_JOINTS,
    WHEEL_JOINTS,
    WHEEL_LINKS,
    RobotParams,
)

DEFAULT_ARM_GAIN = 10.0
DEFAULT_FINGER_GAIN = 10.0


def wrap_angle(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def parse_robot(urdf_path: str | Path) -> dart.dynamics.Skeleton:
    """Parse the URDF with a fixed root, so that odom is welded to the world and base_joint is planar."""
    path = Path(urdf_path).resolve()
    loader = dart.utils.DartLoader()
    options = loader.getOptions()
    options.mDefaultRootJointType = dart.utils.DartLoaderRootJointType.FIXED
    loader.setOptions(options)
    skel = loader.parseSkeleton(str(path))
    if skel is None:
        raise RuntimeError(f"DART could not parse the robot URDF {path}")
    return skel


def _servo_command(q: np.ndarray, q_des: np.ndarray, gain: float, vmax: np.ndarray) -> np.ndarray:
    """Velocity command of a saturated proportional position loop (np.clip's arithmetic, without its dispatch:
    the robot's controllers run it at every physics step)."""
    return np.minimum(np.maximum(gain * (q_des - q), -vmax), vmax)


@dataclass
class DartRobot:
    """Handles on the robot skeleton in a DART world and its stored commands."""

    world: dart.simulation.World
    skeleton: dart.dynamics.Skeleton
    base_joint: dart.dynamics.Joint
    arm_joints: list[dart.dynamics.Joint]
    finger_joints: list[dart.dynamics.Joint]
    wheel_joints: list[dart.dynamics.Joint]
    params: RobotParams = field(default_factory=RobotParams)
    base_command: tuple[float, float] = (0.0, 0.0)
    arm_target: np.ndarray | None = None
    arm_gain: float = DEFAULT_ARM_GAIN
    finger_target: np.ndarray | None = None
    finger_gain: float = DEFAULT_FINGER_GAIN
    arm_vmax: np.ndarray = field(default_factory=lambda: np.full(6, np.inf))
    finger_vmax: np.ndarray = field(default_factory=lambda: np.full(2, np.inf))

    def __post_init__(self) -> None:
        self._base_idx = _dof_indices([self.base_joint])
        self._arm_idx = _dof_indices(self.arm_joints)
        self._finger_idx = _dof_indices(self.finger_joints)
        self._wheel_idx = _dof_indices(self.wheel_joints)
        self._commands = np.zeros(self.skeleton.getNumDofs())

    # ------------------------------------------------------------------ base

    def base_pose(self) -> tuple[float, float, float]:
        """Planar base pose (x, y, yaw) in the world, yaw wrapped to [-pi, pi)."""
        x, y, yaw = (float(v) for v in self.base_joint.getPositions())
        return x, y, wrap_angle(yaw)

    def set_base_pose(self, x: float, y: float, yaw: float) -> None:
        """Teleport the base and stop it."""
        self.base_joint.setPositions(np.array([x, y, yaw], dtype=float))
        self.base_joint.setVelocities(np.zeros(3))

    def set_base_velocity(self, v: float, w: float) -> None:
        """Command unicycle body velocities (forward m/s, yaw rad/s); kept until changed."""
        self.base_command = (float(v), float(w))

    def wheel_speeds(self, v: float, w: float) -> tuple[float, float]:
        """Left and right wheel angular velocities of a differential drive for body v, w."""
        half, r = self.params.wheel_track / 2.0, self.params.wheel_radius
        return (v - w * half) / r, (v + w * half) / r

    def wheel_positions(self) -> np.ndarray:
        """Left and right wheel angles."""
        return np.array([j.getPosition(0) for j in self.wheel_joints])

    def _base_commands(self, yaw: float, cmd: np.ndarray) -> None:
        """World-frame planar velocity command from the body command (midpoint yaw of the next step)."""
        v, w = self.base_command
        yaw = float(yaw) + 0.5 * w * self.world.getTimeStep()
        cmd[self._base_idx] = (v * math.cos(yaw), v * math.sin(yaw), w)
        cmd[self._wheel_idx] = self.wheel_speeds(v, w)

    # ------------------------------------------------------------------ arm and fingers

    def arm_positions(self) -> np.ndarray:
        """Arm joint angles."""
        return self.skeleton.getPositions()[self._arm_idx]

    def arm_velocities(self) -> np.ndarray:
        """Arm joint velocities."""
        return np.array([j.getVelocity(0) for j in self.arm_joints])

    def set_arm_positions(self, q: np.ndarray) -> None:
        """Teleport the arm (for resets) and hold it there."""
        _teleport(self.arm_joints, q)
        self.arm_target = np.asarray(q, dtype=float).copy()

    def command_arm_positions(self, q_des: np.ndarray, gain: float = DEFAULT_ARM_GAIN) -> None:
        """Drive the arm toward q_des with a saturated P loop on the SERVO velocity motors."""
        self.arm_target = np.asarray(q_des, dtype=float).copy()
        self.arm_gain = float(gain)

    def finger_positions(self) -> np.ndarray:
        """Left and right finger openings."""
        return self.skeleton.getPositions()[self._finger_idx]

    def set_finger_positions(self, q: np.ndarray) -> None:
        """Teleport the fingers and hold them there."""
        _teleport(self.finger_joints, q)
        self.finger_target = np.asarray(q, dtype=float).copy()

    def command_finger_positions(self, q_des: np.ndarray, gain: float = DEFAULT_FINGER_GAIN) -> None:
        """Drive the fingers toward q_des (their force is capped by the URDF effort)."""
        self.finger_target = np.asarray(q_des, dtype=float).copy()
        self.finger_gain = float(gain)

    # ------------------------------------------------------------------ stepping and frames

    def apply_commands(self) -> None:
        """Apply the stored base, arm and finger commands (DART clears commands after a step)."""
        q = self.skeleton.getPositions()
        cmd = self._commands
        cmd.fill(0.0)
        self._base_commands(q[self._base_idx[2]], cmd)
        if self.arm_target is not None:
            cmd[self._arm_idx] = _servo_command(q[self._arm_idx], self.arm_target, self.arm_gain, self.arm_vmax)
        if self.finger_target is not None:
            cmd[self._finger_idx] = _servo_command(q[self._finger_idx], self.finger_target, self.finger_gain,
                                                   self.finger_vmax)
        self.skeleton.setCommands(cmd)

    def step(self, n: int = 1) -> None:
        """Advance the world n steps, applying the commands before each."""
        for _ in range(n):
            self.apply_commands()
            self.world.step()

    def frame_pose(self, name: str) -> np.ndarray:
        """4x4 world transform of a body node (link) by name."""
        node = self.skeleton.getBodyNode(name)
        if node is None:
            raise KeyError(f"no body node {name!r} in the robot")
        return np.array(node.getWorldTransform().matrix())


def _teleport(joints: list[dart.dynamics.Joint], q: np.ndarray) -> None:
    """Set single-DOF joint positions and zero their velocities."""
    for joint, qi in zip(joints, np.asarray(q, dtype=float), strict=True):
        joint.setPosition(0, float(qi))
        joint.setVelocity(0, 0.0)


def _dof_indices(joints: list[dart.dynamics.Joint]) -> np.ndarray:
    """Skeleton indices of the joints' degrees of freedom, in joint order."""
    return np.array([j.getIndexInSkeleton(k) for j in joints for k in range(j.getNumDofs())], dtype=np.int64)


def _configure_servo(joint: dart.dynamics.Joint) -> float:
    """Limit-enforced SERVO joint (force limit = URDF effort); returns the URDF velocity limit."""
    vmax = float(joint.getVelocityUpperLimit(0))
    joint.setLimitEnforcement(True)
    joint.setActuatorType(dart.dynamics.ActuatorType.SERVO)
    joint.setVelocityLowerLimit(0, -math.inf)
    joint.setVelocityUpperLimit(0, math.inf)
    return vmax


def _joints(skel: dart.dynamics.Skeleton, names: tuple[str, ...]) -> list[dart.dynamics.Joint]:
    """Joints by name, failing loudly on a missing one."""
    joints = [skel.getJoint(n) for n in names]
    missing = [n for n, j in zip(names, joints, strict=True) if j is None]
    if missing:
        raise KeyError(f"robot URDF lacks joints {missing}")
    return joints


def load_robot(
    world: dart.simulation.World, urdf_path: str | Path, params: RobotParams | None = None
) -> DartRobot:
    """Load the robot into the world: kinematic planar base, SERVO arm and fingers, inert wheels."""
    skel = parse_robot(urdf_path)
    world.addSkeleton(skel)
    base = skel.getJoint(BASE_JOINT)
    if not isinstance(base, dart.dynamics.PlanarJoint):
        raise TypeError(f"{BASE_JOINT} loaded as {type(base).__name__}, expected PlanarJoint")
    base.setActuatorType(dart.dynamics.ActuatorType.VELOCITY)
    base.setDofName(2, f"{BASE_JOINT}_yaw")  # the loader names it "default"
    arm, fingers, wheels = (_joints(skel, names) for names in (ARM_JOINTS, FINGER_JOINTS, WHEEL_JOINTS))
    arm_vmax = np.array([_configure_servo(j) for j in arm])
    finger_vmax = np.array([_configure_servo(j) for j in fingers])
    for joint in wheels:
        joint.setActuatorType(dart.dynamics.ActuatorType.VELOCITY)
    for name in WHEEL_LINKS + CASTER_LINKS:
        skel.getBodyNode(name).setCollidable(False)
    robot = DartRobot(world, skel, base, arm, fingers, wheels, params or RobotParams())
    robot.arm_vmax, robot.finger_vmax = arm_vmax, finger_vmax
    robot.arm_target = robot.arm_positions()
    robot.finger_target = robot.finger_positions()
    return robot
