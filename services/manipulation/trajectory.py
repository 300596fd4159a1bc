"""Timed arm trajectories: straight joint-space moves, segment timing and the check for joint jumps."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from services.manipulation.unreachable import Unreachable
from world.robot import ARM_JOINTS, RobotParams

MAX_JUMP = 0.5  # rad between consecutive trajectory points
JOINT_SPEED = 0.4  # fraction of each joint's velocity limit in free motion
MIN_SEGMENT = 0.1  # s between trajectory points at least


@dataclass(frozen=True)
class Trajectory:
    """An arm trajectory: joint names, times from its start (s) and positions (N x 6)."""

    names: list[str]
    times: np.ndarray
    positions: np.ndarray

    @property
    def duration(self) -> float:
        """Time of the last point."""
        return float(self.times[-1])

    @property
    def end(self) -> np.ndarray:
        """Positions at the last point."""
        return self.positions[-1]


def _segment_time(q0: np.ndarray, q1: np.ndarray, speed: float = JOINT_SPEED) -> float:
    """Duration of a straight joint-space move at a fraction of the velocity limits."""
    vmax = np.array(RobotParams().arm_velocity) * speed
    return max(float(np.max(np.abs(q1 - q0) / vmax)), MIN_SEGMENT)


def timed(points: Sequence[np.ndarray], q_start: np.ndarray, min_times: Sequence[float] | None = None) -> Trajectory:
    """Trajectory through points from q_start, each segment timed by the joint speeds (or a minimum)."""
    times, t, prev = [], 0.0, np.asarray(q_start, dtype=float)
    for i, q in enumerate(points):
        dt = _segment_time(prev, q)
        if min_times is not None:
            dt = max(dt, min_times[i])
        t += dt
        times.append(t)
        prev = q
    return Trajectory(list(ARM_JOINTS), np.array(times), np.array(points, dtype=float))


def joint_path(q0: np.ndarray, q1: np.ndarray, max_jump: float = MAX_JUMP / 2) -> list[np.ndarray]:
    """Points of a straight joint-space move (q0 excluded), no joint stepping more than max_jump."""
    n = max(1, math.ceil(float(np.max(np.abs(q1 - q0))) / max_jump))
    return [q0 + (q1 - q0) * k / n for k in range(1, n + 1)]


def check_jumps(q_start: np.ndarray, points: Sequence[np.ndarray], what: str) -> None:
    """Raise Unreachable if consecutive points are more than MAX_JUMP apart in any joint."""
    prev = q_start
    for q in points:
        jump = float(np.max(np.abs(q - prev)))
        if jump > MAX_JUMP:
            raise Unreachable(f"{what}: the IK branch jumps by {jump:.2f} rad between waypoints")
        prev = q
