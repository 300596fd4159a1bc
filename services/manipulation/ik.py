"""Arm inverse kinematics with placo, the mobile base held at a given planar pose."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np
import placo

from world.robot import (
    ARM_JOINTS,
    ARM_SEEDS,
    BASE_JOINT,
    CAMERA_OPTICAL_FRAME,
    EE_LINK,
    FINGER_JOINTS,
    WHEEL_JOINTS,
    RobotParams,
    urdf_path,
)

BasePose = tuple[float, float, float]
POSITION_TOLERANCE = 1e-3  # m
ORIENTATION_TOLERANCE = 1e-2  # rad
UP = np.array([0.0, 0.0, 1.0])
MIN_WRIST_SIN = 0.1  # |sin q5|, off the wrist singularity (holding a door, the arm locks when crossing it)
MIN_ELBOW_SIN = 0.2  # |sin q3|, off the stretched-arm singularity


@dataclass(frozen=True)
class IKResult:
    """Arm angles found for a target and how far the frame ended from it."""

    q: np.ndarray
    position_error: float
    orientation_error: float
    success: bool


def rotation_angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    """Angle of the rotation between two rotation matrices."""
    D = (np.asarray(Ra).T @ np.asarray(Rb)).tolist()
    s = math.hypot(D[2][1] - D[1][2], D[0][2] - D[2][0], D[1][0] - D[0][1]) / 2.0
    return math.atan2(s, (D[0][0] + D[1][1] + D[2][2] - 1.0) / 2.0)


def look_rotation(direction: np.ndarray, up: np.ndarray = UP) -> np.ndarray:
    """Optical-frame rotation (z along direction, x right, y down) with the image upright about `up`."""
    z = np.asarray(direction, dtype=float)
    z = z / np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-6:  # looking along up: any roll, pick one
        x = np.cross(z, [1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.cross(z, [0.0, 1.0, 0.0])
    x = x / np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


class ArmIK:
    """Local placo IK of the six arm joints, restarted from each seed, best result kept."""

    def __init__(
        self,
        urdf: str | Path | None = None,
        max_steps: int = 100,
        position_tolerance: float = POSITION_TOLERANCE,
        orientation_tolerance: float = ORIENTATION_TOLERANCE,
    ) -> None:
        self.robot = placo.RobotWrapper(str(urdf or urdf_path()), placo.Flags.ignore_collisions)
        self.solver = placo.KinematicsSolver(self.robot)
        self.solver.mask_fbase(True)
        for name in (BASE_JOINT, *WHEEL_JOINTS, *FINGER_JOINTS):
            self.solver.mask_dof(name)
        self.solver.enable_joint_limits(True)
        self.solver.add_regularization_task(1e-4)
        self.max_steps = max_steps
        self.position_tolerance = position_tolerance
        self.orientation_tolerance = orientation_tolerance
        params = RobotParams()
        self.lower = np.array(params.arm_lower)
        self.upper = np.array(params.arm_upper)
        self._frame_task: placo.FrameTask | None = None
        self._task_frame = ""

    # ------------------------------------------------------------------ state

    def set_base(self, base_pose: BasePose) -> None:
        """Put the planar base joint at (x, y, yaw)."""
        x, y, yaw = base_pose
        i = self.robot.get_joint_offset(BASE_JOINT)
        self.robot.state.q[i : i + 4] = [x, y, math.cos(yaw), math.sin(yaw)]

    def set_arm(self, q: Sequence[float] | np.ndarray) -> None:
        """Put the arm joints at q (clipped into the limits)."""
        q = np.clip(np.asarray(q, dtype=float), self.lower, self.upper)
        for name, qi in zip(ARM_JOINTS, q, strict=True):
            self.robot.set_joint(name, float(qi))

    def arm(self) -> np.ndarray:
        """Current arm joint angles of the model."""
        return np.array([self.robot.get_joint(n) for n in ARM_JOINTS])

    def forward(self, q: Sequence[float] | np.ndarray, base_pose: BasePose, frame: str = EE_LINK) -> np.ndarray:
        """World pose of a frame for arm angles q with the base at base_pose."""
        self.set_base(base_pose)
        self.set_arm(q)
        self.robot.update_kinematics()
        return np.array(self.robot.get_T_world_frame(frame))

    # ------------------------------------------------------------------ solving

    def _task(self, frame: str, orientation_weight: float) -> placo.FrameTask:
        """The frame task of `frame` (replacing one of another frame), with the orientation weight."""
        if self._task_frame != frame:
            if self._frame_task is not None:
                self.solver.remove_task(self._frame_task)
            self._frame_task = self.solver.add_frame_task(frame, np.eye(4))
            self._task_frame = frame
        assert self._frame_task is not None
        self._frame_task.configure(frame, "soft", 1.0, orientation_weight)
        return self._frame_task

    def _errors(self, frame: str, target: np.ndarray) -> tuple[float, float]:
        """Position and orientation errors of a frame against a target."""
        T = self.robot.get_T_world_frame(frame)
        p, q = T[:3, 3], target[:3, 3]
        pos = math.hypot(float(p[0] - q[0]), float(p[1] - q[1]), float(p[2] - q[2]))
        return pos, rotation_angle(T[:3, :3], target[:3, :3])

    def _from_seed(self, seed: np.ndarray, frame: str, target: np.ndarray, use_orientation: bool) -> IKResult:
        """Iterate the solver from one seed until converged or out of steps."""
        self.set_arm(seed)
        self.robot.update_kinematics()
        pos, rot = self._errors(frame, target)
        for _ in range(self.max_steps):
            if self._converged(pos, rot, use_orientation):
                break
            try:
                self.solver.solve(True)
            except RuntimeError:  # placo: "Infeasible QP" at rare states next to a joint limit: no solution here
                return IKResult(self.arm(), pos, rot, False)
            self.robot.update_kinematics()
            pos, rot = self._errors(frame, target)
        return IKResult(self.arm(), pos, rot, self._converged(pos, rot, use_orientation))

    def _converged(self, pos: float, rot: float, use_orientation: bool) -> bool:
        """Whether errors are within the tolerances."""
        return pos <= self.position_tolerance and (not use_orientation or rot <= self.orientation_tolerance)

    def solve(
        self,
        T_world_target: np.ndarray,
        base_pose: BasePose,
        seeds: Sequence[Sequence[float]] | np.ndarray = ARM_SEEDS,
        frame: str = EE_LINK,
        orientation_weight: float = 1.0,
    ) -> IKResult:
        """Arm angles putting `frame` at a world pose with the base at base_pose; best over the seeds."""
        target = np.asarray(T_world_target, dtype=float)
        self.set_base(base_pose)
        task = self._task(frame, orientation_weight)
        task.T_world_frame = target
        use_orientation = orientation_weight > 0
        best: IKResult | None = None
        for seed in np.atleast_2d(np.asarray(seeds, dtype=float)):
            res = self._from_seed(seed, frame, target, use_orientation)
            if best is None or _score(res, use_orientation) < _score(best, use_orientation):
                best = res
            if best.success:
                break
        assert best is not None, "no seed given"
        return best

    def camera_pose_ik(
        self,
        position: np.ndarray,
        direction: np.ndarray,
        base_pose: BasePose,
        seeds: Sequence[Sequence[float]] | np.ndarray = ARM_SEEDS,
        up: np.ndarray = UP,
    ) -> IKResult:
        """Arm angles putting the camera's optical center at a position, looking along a direction, upright."""
        T = np.eye(4)
        T[:3, :3] = look_rotation(np.asarray(direction, dtype=float), up)
        T[:3, 3] = position
        return self.solve(T, base_pose, seeds, frame=CAMERA_OPTICAL_FRAME)


def _score(res: IKResult, use_orientation: bool) -> float:
    """Ranking of IK results: successes first, then the weighted error."""
    err = res.position_error + (0.1 * res.orientation_error if use_orientation else 0.0)
    return err - (10.0 if res.success else 0.0)


@cache
def arm_ik() -> ArmIK:
    """The shared IK model of the packaged robot."""
    return ArmIK()


def singular(q: np.ndarray) -> bool:
    """Whether arm angles are at the wrist (q5 = 0 or pi) or near the elbow (q3 = 0) singularity."""
    return abs(math.sin(float(q[4]))) < MIN_WRIST_SIN or abs(math.sin(float(q[2]))) < MIN_ELBOW_SIN
