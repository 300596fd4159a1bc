"""Tests of the robot description: URDF, DH kinematics against DART and placo, base drive, arm servo, IK."""

from __future__ import annotations

import math

import dartpy as dart
import numpy as np
import placo
import pytest

from services.sim_bridge.dart_robot import DartRobot, load_robot
from support.placo_ik import solve_arm
from world.robot import (
    ARM_HOME,
    ARM_JOINTS,
    ARM_SEEDS,
    BASE_JOINT,
    CAMERA_OPTICAL_FRAME,
    EE_LINK,
    LASER_FRONT_LINK,
    LASER_REAR_LINK,
    RobotParams,
    T_base_arm,
    T_world_base,
    dh_forward,
    make_urdf,
    urdf_path,
)

PARAMS = RobotParams()
LOWER = np.array(PARAMS.arm_lower)
UPPER = np.array(PARAMS.arm_upper)
# tool looking along world +x with the camera upright (tool x down, y left)
R_FORWARD = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])


def make_world(dt: float = 0.001) -> tuple[dart.simulation.World, DartRobot]:
    """An empty world with gravity holding only the robot."""
    world = dart.simulation.World()
    world.setTimeStep(dt)
    world.setGravity(np.array([0.0, 0.0, -9.81]))
    return world, load_robot(world, urdf_path())


def make_placo() -> placo.RobotWrapper:
    """placo model of the packaged URDF."""
    return placo.RobotWrapper(str(urdf_path()), placo.Flags.ignore_collisions)


def placo_set_base(robot: placo.RobotWrapper, x: float, y: float, yaw: float) -> None:
    """Set placo's planar base joint (q entries x, y, cos yaw, sin yaw)."""
    i = robot.get_joint_offset(BASE_JOINT)
    robot.state.q[i : i + 4] = [x, y, math.cos(yaw), math.sin(yaw)]


def rotation_error(Ra: np.ndarray, Rb: np.ndarray) -> float:
    """Angle between two rotations (accurate for small angles)."""
    D = Ra.T @ Rb
    return float(
        math.atan2(
            np.linalg.norm([D[2, 1] - D[1, 2], D[0, 2] - D[2, 0], D[1, 0] - D[0, 1]]) / 2,
            (np.trace(D) - 1) / 2,
        )
    )


def unicycle(v: float, w: float, t: float) -> tuple[float, float, float]:
    """Analytic unicycle pose from the origin after time t."""
    if abs(w) < 1e-12:
        return v * t, 0.0, 0.0
    return v / w * math.sin(w * t), v / w * (1 - math.cos(w * t)), w * t


def test_packaged_urdf_matches_generator() -> None:
    assert urdf_path().is_absolute()
    assert urdf_path().read_text() == make_urdf(RobotParams())


def test_forward_kinematics_agree_dh_dart_placo() -> None:
    _, robot = make_world()
    pw = make_placo()
    rng = np.random.default_rng(7)
    for _ in range(50):
        q = rng.uniform(LOWER, UPPER)
        x, y, yaw = rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-math.pi, math.pi)
        T_dh = T_world_base(x, y, yaw) @ T_base_arm(PARAMS) @ dh_forward(q, PARAMS)
        robot.set_base_pose(x, y, yaw)
        robot.set_arm_positions(q)
        T_dart = robot.frame_pose(EE_LINK)
        placo_set_base(pw, x, y, yaw)
        for name, qi in zip(ARM_JOINTS, q, strict=True):
            pw.set_joint(name, float(qi))
        pw.update_kinematics()
        T_placo = pw.get_T_world_frame(EE_LINK)
        for T in (T_dart, T_placo):
            assert np.linalg.norm(T[:3, 3] - T_dh[:3, 3]) < 1e-9
            assert rotation_error(T[:3, :3], T_dh[:3, :3]) < 1e-9


def test_dart_base_is_planar_and_collision_flags() -> None:
    _, robot = make_world()
    assert isinstance(robot.base_joint, dart.dynamics.PlanarJoint)
    assert robot.base_joint.getActuatorType() == dart.dynamics.ActuatorType.VELOCITY
    for name in ("left_wheel_link", "right_wheel_link", "caster_front_link", "caster_rear_link"):
        assert not robot.skeleton.getBodyNode(name).isCollidable()
    for joint in robot.arm_joints + robot.finger_joints:
        assert joint.areLimitsEnforced()
        assert joint.getActuatorType() == dart.dynamics.ActuatorType.SERVO


@pytest.mark.parametrize(("v", "w"), [(0.4, 0.0), (0.3, 0.6), (0.25, -0.8)])
def test_base_velocity_follows_unicycle(v: float, w: float) -> None:
    _, robot = make_world()
    robot.set_arm_positions(np.array(ARM_HOME))
    robot.set_base_velocity(v, w)
    robot.step(2000)
    x, y, yaw = robot.base_pose()
    ex, ey, eyaw = unicycle(v, w, 2.0)
    assert math.hypot(x - ex, y - ey) < 0.01
    assert abs(math.remainder(yaw - eyaw, 2 * math.pi)) < 1e-3
    left, right = robot.wheel_positions()
    r, half = PARAMS.wheel_radius, PARAMS.wheel_track / 2
    assert left == pytest.approx((v - w * half) * 2.0 / r, abs=1e-2)
    assert right == pytest.approx((v + w * half) * 2.0 / r, abs=1e-2)


def test_arm_servo_reaches_target_against_gravity() -> None:
    _, robot = make_world()
    robot.set_arm_positions(np.array(ARM_HOME))
    target = np.array(ARM_HOME) + np.array([0.4, -0.3, 0.3, -0.2, 0.3, 0.5])
    robot.command_arm_positions(target, gain=10.0)
    robot.command_finger_positions(np.array([0.03, 0.03]))
    robot.step(1000)
    assert np.max(np.abs(robot.arm_positions() - target)) < 1e-3
    assert np.max(np.abs(robot.finger_positions() - 0.03)) < 1e-3
    robot.step(500)  # and holds it
    assert np.max(np.abs(robot.arm_positions() - target)) < 1e-3
    robot.command_arm_positions(np.array(ARM_HOME))  # back, at the velocity limits in the other direction
    robot.command_finger_positions(np.array([0.0, 0.0]))
    robot.step(1000)
    assert np.max(np.abs(robot.arm_positions() - np.array(ARM_HOME))) < 1e-3
    assert np.max(np.abs(robot.finger_positions())) < 1e-3


def test_home_camera_looks_forward_and_sensor_frames() -> None:
    _, robot = make_world()
    robot.set_arm_positions(np.array(ARM_HOME))
    T_cam = robot.frame_pose(CAMERA_OPTICAL_FRAME)
    assert np.allclose(T_cam[:3, 2], [1, 0, 0], atol=1e-12)  # z forward
    assert np.allclose(T_cam[:3, 0], [0, -1, 0], atol=1e-12)  # x right
    assert np.allclose(T_cam[:3, 1], [0, 0, -1], atol=1e-12)  # y down
    assert np.allclose(robot.frame_pose(EE_LINK)[:3, :3], R_FORWARD, atol=1e-12)
    front, rear = robot.frame_pose(LASER_FRONT_LINK), robot.frame_pose(LASER_REAR_LINK)
    assert np.allclose(front[:3, 3], [0.275, 0.225, 0.20])
    assert np.allclose(rear[:3, 3], [-0.275, -0.225, 0.20])
    assert math.atan2(front[1, 0], front[0, 0]) == pytest.approx(math.pi / 4)
    assert math.atan2(rear[1, 0], rear[0, 0]) == pytest.approx(-3 * math.pi / 4)
    assert 0.75 <= PARAMS.shoulder_height <= 0.85


def ik_solve(seed: tuple[float, ...], target: np.ndarray, steps: int = 50) -> placo.RobotWrapper:
    """Arm-only placo IK for an ee_link world target from a seed configuration."""
    return solve_arm(seed, target, steps)


def forward_target(x: float, y: float, z: float) -> np.ndarray:
    """ee_link world target at (x, y, z) with the tool looking forward."""
    target = np.eye(4)
    target[:3, :3] = R_FORWARD
    target[:3, 3] = [x, y, z]
    return target


def test_placo_ik_reaches_target_in_front() -> None:
    target = forward_target(0.6, 0.0, 1.0)
    pw = ik_solve(ARM_HOME, target)
    T = pw.get_T_world_frame(EE_LINK)
    assert np.linalg.norm(T[:3, 3] - target[:3, 3]) < 1e-4
    assert rotation_error(T[:3, :3], R_FORWARD) < 1e-3
    q = np.array([pw.get_joint(n) for n in ARM_JOINTS])
    assert np.all(q >= LOWER - 1e-9) and np.all(q <= UPPER + 1e-9)
    assert np.allclose(T @ np.linalg.inv(dh_forward(q)), T_base_arm(PARAMS), atol=1e-9)
    i = pw.get_joint_offset(BASE_JOINT)
    assert np.allclose(pw.state.q[i : i + 4], [0, 0, 1, 0])  # masked planar base stays put


@pytest.mark.parametrize("z", [0.3, 0.9, 1.5])
def test_handle_heights_reachable_from_seeds(z: float) -> None:
    target = forward_target(0.65, 0.0, z)
    errors = []
    for seed in ARM_SEEDS:
        assert np.allclose(dh_forward(np.array(seed))[:3, :3], R_FORWARD, atol=1e-12)
        T = ik_solve(seed, target, steps=100).get_T_world_frame(EE_LINK)
        errors.append(np.linalg.norm(T[:3, 3] - target[:3, 3]) + rotation_error(T[:3, :3], R_FORWARD))
    assert min(errors) < 1e-4
