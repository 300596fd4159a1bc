"""Arm-only placo IK on the packaged URDF, for tests that need arm angles reaching a pose."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import placo

from world.robot import ARM_JOINTS, BASE_JOINT, EE_LINK, FINGER_JOINTS, WHEEL_JOINTS, urdf_path


def solve_arm(seed: Sequence[float], target: np.ndarray, steps: int) -> placo.RobotWrapper:
    """The placo model after `steps` solves of a soft ee_link frame task from `seed` (base, wheels, fingers fixed)."""
    pw = placo.RobotWrapper(str(urdf_path()), placo.Flags.ignore_collisions)
    for name, qi in zip(ARM_JOINTS, seed, strict=True):
        pw.set_joint(name, float(qi))
    pw.update_kinematics()
    solver = placo.KinematicsSolver(pw)
    solver.mask_fbase(True)
    for name in (BASE_JOINT, *WHEEL_JOINTS, *FINGER_JOINTS):
        solver.mask_dof(name)
    solver.enable_joint_limits(True)
    solver.add_frame_task(EE_LINK, target).configure("ee", "soft", 1.0, 1.0)
    solver.add_regularization_task(1e-4)
    for _ in range(steps):
        solver.solve(True)
        pw.update_kinematics()
    return pw
