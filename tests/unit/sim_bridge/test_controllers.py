"""Tests of the robot-driver controllers on ideal plants (pure numpy, no physics)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.sim_bridge.controllers import GripperMover, PathFollower, TrajectoryFollower, wrap

DT = 0.002


def drive_unicycle(follower: PathFollower, pose: tuple[float, float, float], max_time: float,
                   dt: float = DT, backing: bool = False) -> tuple[float, float, float]:
    """Integrate an ideal unicycle under the follower's commands until it ends or max_time passes
    (backing: it may drive backward)."""
    x, y, yaw = pose
    for _ in range(int(max_time / dt)):
        v, w = follower.command(x, y, wrap(yaw), dt)
        if follower.outcome is not None:
            break
        assert v >= 0.0 or backing
        assert abs(v) <= follower.max_linear + 1e-12
        assert abs(w) <= follower.max_angular + 1e-12
        mid = yaw + 0.5 * w * dt
        x, y, yaw = x + v * math.cos(mid) * dt, y + v * math.sin(mid) * dt, yaw + w * dt
    return x, y, wrap(yaw)


def test_wrap_range() -> None:
    for a in np.linspace(-10.0, 10.0, 101):
        w = wrap(float(a))
        assert -math.pi <= w < math.pi
        assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-12)
        assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-12)


def test_path_follower_reaches_waypoints_and_final_yaw() -> None:
    path = np.array([[1.0, 0.0, 0.0], [1.0, 1.0, math.pi / 2], [0.0, 1.5, -math.pi / 2]])
    follower = PathFollower(path, max_linear=0.5, max_angular=1.5)
    x, y, yaw = drive_unicycle(follower, (0.0, 0.0, 0.3), max_time=30.0)
    assert follower.outcome is not None and follower.outcome.success, follower.outcome
    assert follower.outcome.message == "path completed"
    assert follower.index == len(path) - 1
    assert math.hypot(x - 0.0, y - 1.5) <= follower.position_tolerance
    assert abs(wrap(yaw + math.pi / 2)) <= follower.yaw_tolerance
    length = 1.0 + 1.0 + math.hypot(1.0, 0.5)
    assert follower.distance == pytest.approx(length, abs=0.1)
    assert follower.turned > math.pi / 2
    assert follower.elapsed < follower.timeout


def test_path_follower_turns_in_place_for_yaw_only_goal() -> None:
    follower = PathFollower(np.array([0.0, 0.0, 2.0]))
    x, y, yaw = drive_unicycle(follower, (0.0, 0.0, 0.0), max_time=10.0)
    assert follower.outcome is not None and follower.outcome.success
    assert math.hypot(x, y) < 1e-12
    assert abs(wrap(yaw - 2.0)) <= follower.yaw_tolerance
    assert follower.distance < 1e-12
    assert follower.turned == pytest.approx(2.0, abs=follower.yaw_tolerance)


def test_path_follower_backs_up_to_a_near_goal_behind_it() -> None:
    follower = PathFollower(np.array([[-0.4, 0.05, 0.1]]))
    x, y, yaw = drive_unicycle(follower, (0.0, 0.0, 0.1), max_time=20.0, backing=True)
    assert follower.outcome is not None and follower.outcome.success
    assert math.hypot(x + 0.4, y - 0.05) <= follower.position_tolerance
    assert follower.turned < 1.0  # no turn on the spot toward the goal and back (2π)
    straight = PathFollower(np.array([[-0.5, 0.0, 0.0]]))
    drive_unicycle(straight, (0.0, 0.0, 0.0), max_time=20.0, backing=True)
    assert straight.outcome is not None and straight.outcome.success and straight.turned < 1e-6
    far = PathFollower(np.array([[-1.5, 0.0, 0.0]]))  # beyond reverse_within: it turns around and drives
    drive_unicycle(far, (0.0, 0.0, 0.0), max_time=30.0)
    assert far.outcome is not None and far.outcome.success and far.turned > 2 * math.pi - 0.1


def test_path_follower_speeds_up_gently_and_stops_at_once() -> None:
    follower = PathFollower(np.array([[2.0, 0.0, math.pi]]))
    x, y, yaw, sent = 0.0, 0.0, 0.0, []
    for _ in range(int(20.0 / DT)):
        v, w = follower.command(x, y, wrap(yaw), DT)
        if follower.outcome is not None:
            break
        sent.append((v, w))
        mid = yaw + 0.5 * w * DT
        x, y, yaw = x + v * math.cos(mid) * DT, y + v * math.sin(mid) * DT, yaw + w * DT
    assert follower.outcome is not None and follower.outcome.success
    v, w = np.array(sent).T
    assert np.all(np.diff(np.abs(v)) <= follower.linear_accel * DT + 1e-12)
    assert np.all(np.diff(np.abs(w)) <= follower.angular_accel * DT + 1e-12)
    assert v.max() == pytest.approx(follower.max_linear)  # it still reaches full speed
    assert np.min(np.diff(v)) < -5 * follower.linear_accel * DT  # and slows down faster than it speeds up


def test_path_follower_times_out() -> None:
    follower = PathFollower(np.array([[10.0, 0.0, 0.0]]), max_linear=0.5, timeout=2.0)
    x, _, _ = drive_unicycle(follower, (0.0, 0.0, 0.0), max_time=5.0)
    assert follower.outcome is not None and not follower.outcome.success
    assert "timed out" in follower.outcome.message
    assert follower.elapsed == pytest.approx(2.0, abs=2 * DT)
    assert x < 1.5
    assert follower.command(x, 0.0, 0.0, DT) == (0.0, 0.0)


def test_path_follower_times_out_when_stuck() -> None:
    follower = PathFollower(np.array([[1.0, 0.0, 0.0]]), timeout=1.0)
    for _ in range(int(1.5 / DT)):
        follower.command(0.0, 0.0, 0.0, DT)  # the base never moves
        if follower.outcome is not None:
            break
    assert follower.outcome is not None and not follower.outcome.success
    assert "waypoint 0" in follower.outcome.message


def test_path_follower_needs_a_pose() -> None:
    with pytest.raises(ValueError, match="at least one pose"):
        PathFollower(np.zeros((0, 3)))


def make_trajectory(start: np.ndarray | None = None, **kwargs: float) -> TrajectoryFollower:
    """A two-joint, two-point trajectory from a start configuration."""
    times = np.array([1.0, 2.0])
    positions = np.array([[1.0, -1.0], [2.0, 0.0]])
    return TrajectoryFollower(times, positions, np.zeros(2) if start is None else start, **kwargs)


def test_trajectory_setpoint_interpolates_from_start() -> None:
    traj = make_trajectory()
    np.testing.assert_allclose(traj.setpoint(0.0), [0.0, 0.0])
    np.testing.assert_allclose(traj.setpoint(0.5), [0.5, -0.5])
    np.testing.assert_allclose(traj.setpoint(1.0), [1.0, -1.0])
    np.testing.assert_allclose(traj.setpoint(1.5), [1.5, -0.5])
    np.testing.assert_allclose(traj.setpoint(2.0), [2.0, 0.0])
    np.testing.assert_allclose(traj.setpoint(5.0), [2.0, 0.0])  # held after the end


def test_trajectory_with_a_point_at_time_zero_starts_there() -> None:
    traj = TrajectoryFollower(np.array([0.0, 1.0]), np.array([[1.0], [3.0]]), np.array([-5.0]))
    np.testing.assert_allclose(traj.setpoint(0.0), [1.0])
    np.testing.assert_allclose(traj.setpoint(0.25), [1.5])


@pytest.mark.parametrize(
    ("times", "positions"),
    [
        ([1.0, 1.0], [[0.0], [1.0]]),  # not strictly increasing
        ([2.0, 1.0], [[0.0], [1.0]]),  # decreasing
        ([-1.0, 1.0], [[0.0], [1.0]]),  # negative time
        ([1.0, 2.0], [[0.0]]),  # fewer positions than times
        ([], np.zeros((0, 1))),  # empty
        ([1.0], [1.0]),  # positions not 2-D
    ],
)
def test_trajectory_validation(times: list[float], positions: list[list[float]]) -> None:
    with pytest.raises(ValueError):
        TrajectoryFollower(np.array(times), np.array(positions), np.zeros(1))


def test_trajectory_succeeds_when_followed() -> None:
    traj = make_trajectory()
    q = np.zeros(2)
    steps = 0
    while traj.outcome is None and steps < 10_000:
        q = traj.command(q, DT)  # an ideal servo: q is the last setpoint
        steps += 1
    assert traj.outcome is not None and traj.outcome.success
    assert traj.outcome.message == "trajectory completed"
    assert traj.elapsed == pytest.approx(2.0, abs=2 * DT)
    np.testing.assert_allclose(q, [2.0, 0.0], atol=traj.tolerance)


def test_trajectory_succeeds_with_lagging_servo() -> None:
    traj = make_trajectory(tolerance=0.01)
    q = np.zeros(2)
    while traj.outcome is None and traj.elapsed < 10.0:
        q = q + 10.0 * (traj.command(q, DT) - q) * DT  # first-order lag, time constant 0.1 s
    assert traj.outcome is not None and traj.outcome.success
    assert 2.0 < traj.elapsed < 2.0 + traj.settle_time


def test_trajectory_fails_after_settle_time_when_stuck() -> None:
    traj = make_trajectory(settle_time=0.5)
    q = np.zeros(2)
    while traj.outcome is None and traj.elapsed < 10.0:
        traj.command(q, DT)  # the joints never move
    assert traj.outcome is not None and not traj.outcome.success
    assert "goal not reached" in traj.outcome.message
    assert traj.elapsed == pytest.approx(2.5, abs=2 * DT)


def run_gripper(mover: GripperMover, opening: float, plant_limit: float | None, speed: float = 0.1,
                max_time: float = 10.0) -> float:
    """Move an ideal finger plant (speed-limited, optionally blocked at plant_limit) until the mover ends."""
    while mover.outcome is None and mover.elapsed < max_time:
        target = mover.command(opening, DT)
        step = float(np.clip(target - opening, -speed * DT, speed * DT))
        opening += step
        if plant_limit is not None:
            opening = max(opening, plant_limit)  # an object between the fingers
    return opening


def test_gripper_reaches_opening() -> None:
    mover = GripperMover(0.01)
    opening = run_gripper(mover, 0.04, None)
    assert mover.outcome is not None and mover.outcome.success
    assert mover.outcome.message == "opening reached"
    assert abs(opening - 0.01) <= mover.tolerance + 1e-12
    assert mover.elapsed == pytest.approx(0.3, abs=0.05)  # 3 cm at 0.1 m/s


def test_gripper_stall_on_object_is_success() -> None:
    mover = GripperMover(0.0)
    opening = run_gripper(mover, 0.04, plant_limit=0.02)
    assert mover.outcome is not None and mover.outcome.success
    assert "stopped at 0.0200" in mover.outcome.message
    assert opening == pytest.approx(0.02)
    assert mover.elapsed < 0.2 + mover.stall_time + 0.05


def test_gripper_times_out_when_creeping() -> None:
    mover = GripperMover(0.0, timeout=1.0)
    run_gripper(mover, 0.04, None, speed=0.01)  # too slow to arrive in time, never stalls
    assert mover.outcome is not None and not mover.outcome.success
    assert "not reached" in mover.outcome.message
