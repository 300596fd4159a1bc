"""The pose tracker: odometry by stamp with map->odom from tf; hostile odometry is refused, not stored."""

from __future__ import annotations

import numpy as np

from bus.posetrack import PoseTracker
from bus.rosmsg import tf_message
from services.mapping.messages import odometry_msg


def at(x: float) -> np.ndarray:
    T = np.eye(4)
    T[0, 3] = x
    return T


def test_odometry_with_a_negative_stamp_or_a_non_finite_pose_is_refused_and_the_last_good_pose_stays() -> None:
    restarts = []
    poses = PoseTracker(on_restart=lambda: restarts.append(1))
    poses.on_tf(tf_message(0.0, [("map", "odom", np.eye(4))]), static=True)
    poses.on_odom(odometry_msg(1.0, at(0.5), 0.0, 0.0))
    poses.on_odom(odometry_msg(2.0, at(np.nan), 0.0, 0.0))
    before_time = odometry_msg(2.5, at(0.7), 0.0, 0.0)
    before_time.header.stamp.sec = -5  # a stamp's seconds are an int32: negative is the worst it gets
    poses.on_odom(before_time)
    zero = odometry_msg(3.0, at(0.9), 0.0, 0.0)
    q = zero.pose.pose.orientation
    q.x = q.y = q.z = q.w = 0.0
    poses.on_odom(zero)
    assert poses.refused == 3 and restarts == []
    assert poses.latest_planar() == (0.5, 0.0, 0.0)


def test_with_a_clock_a_future_or_stale_pose_is_refused_and_a_reset_still_restarts() -> None:
    from bus.admission import StampGate

    restarts = []
    gate = StampGate(max_lead=5.0)
    poses = PoseTracker(on_restart=lambda: restarts.append(1), gate=gate)
    poses.on_tf(tf_message(0.0, [("map", "odom", np.eye(4))]), static=True)
    gate.on_clock(10.0)
    poses.on_odom(odometry_msg(10.0, at(1.0), 0.0, 0.0))
    poses.on_odom(odometry_msg(2_000_000.0, at(9.0), 0.0, 0.0))  # from the future
    poses.on_odom(odometry_msg(3.0, at(7.0), 0.0, 0.0))  # stale: the clock did not go back
    assert poses.refused == 2 and restarts == [] and poses.latest_planar() == (1.0, 0.0, 0.0)
    gate.on_clock(0.2)  # the simulation was reset
    poses.on_odom(odometry_msg(0.1, at(0.0), 0.0, 0.0))
    assert restarts == [1] and poses.latest_planar() == (0.0, 0.0, 0.0)


def test_a_pose_waits_for_the_map_correction_of_its_own_stamp_whichever_topic_came_first() -> None:
    # the bus may deliver odometry at t before the map->odom of t: the older correction must not be used
    poses = PoseTracker()
    poses.on_tf(tf_message(1.0, [("map", "odom", at(0.0))]))
    poses.on_odom(odometry_msg(1.0, at(0.5), 0.0, 0.0))
    poses.on_odom(odometry_msg(2.0, at(0.6), 0.0, 0.0))
    assert poses.pose_at(2.0) is None and not poses.wait_until(2.0, 0.01)
    assert poses.latest_planar() == (0.5, 0.0, 0.0)  # the newest stamp both have reached
    poses.on_tf(tf_message(2.0, [("map", "odom", at(0.1))]))
    assert poses.wait_until(2.0, 0.01)
    np.testing.assert_allclose(poses.pose_at(2.0), at(0.7))
    np.testing.assert_allclose(poses.pose_at(1.0), at(0.5))
