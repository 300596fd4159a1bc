"""The transform tree: chains, stamps, history per moving link, restarts."""

from __future__ import annotations

import numpy as np

from bus.rosmsg import tf_message
from bus.tfbuffer import HISTORY_SECONDS, TfBuffer


def shift(x: float) -> np.ndarray:
    T = np.eye(4)
    T[0, 3] = x
    return T


def test_lookup_at_a_stamp_uses_each_links_transform_of_that_moment() -> None:
    tf = TfBuffer()
    tf.add_message(tf_message(0.0, [("base", "mast", shift(1.0))]), static=True)
    for k in range(10):
        tf.add_message(tf_message(0.1 * k, [("mast", "camera", shift(0.01 * k))]))
    assert tf.lookup("base", "camera")[0, 3] == 1.09  # newest
    assert abs(tf.lookup("base", "camera", at=0.3)[0, 3] - 1.03) < 1e-9
    assert abs(tf.lookup("base", "camera", at=0.35)[0, 3] - 1.03) < 1e-9  # the last one not after the stamp
    assert tf.lookup("base", "camera", at=0.95) is None  # not arrived yet
    assert tf.lookup("camera", "base") is None  # not an ancestor


def test_history_is_bounded_and_restarts_when_stamps_go_back() -> None:
    tf = TfBuffer()
    n = int(HISTORY_SECONDS * 10) + 50
    for k in range(n):
        tf.add_message(tf_message(0.1 * k, [("a", "b", shift(k))]))
    oldest = tf.lookup("a", "b", at=0.0)[0, 3]  # before the history: the oldest kept
    assert abs(oldest - (n - 1 - HISTORY_SECONDS * 10)) <= 1
    tf.add_message(tf_message(0.05, [("a", "b", shift(-1.0))]))  # the sim was reset
    assert tf.lookup("a", "b")[0, 3] == -1.0
    assert tf.lookup("a", "b", at=1.0) is None


def test_new_frames_beyond_the_bound_and_non_finite_transforms_are_refused_and_counted() -> None:
    tf = TfBuffer(max_frames=4)
    tf.add_message(tf_message(0.0, [("odom", "base", shift(1.0))]))
    tf.add_message(tf_message(0.0, [("base", f"junk{i}", shift(0.0)) for i in range(100)]))
    assert len(tf.edges()) == 4 and tf.refused == 97
    tf.add_message(tf_message(0.1, [("odom", "base", shift(2.0))]))  # a known frame still updates
    assert tf.lookup("odom", "base")[0, 3] == 2.0
    bad = tf_message(0.2, [("odom", "base", shift(np.nan))])
    tf.add_message(bad)
    zero = tf_message(0.3, [("odom", "base", shift(3.0))])
    q = zero.transforms[0].transform.rotation
    q.x = q.y = q.z = q.w = 0.0
    tf.add_message(zero)
    assert tf.refused == 99 and tf.lookup("odom", "base")[0, 3] == 2.0


def test_a_transform_that_would_reparent_a_link_or_change_its_kind_is_refused() -> None:
    tf = TfBuffer()
    tf.add_message(tf_message(0.0, [("base", "mast", shift(1.0))]), static=True)
    tf.add_message(tf_message(0.1, [("mast", "camera", shift(0.5))]))
    tf.add_message(tf_message(0.2, [("map", "camera", shift(9.0))]))  # a new parent
    tf.add_message(tf_message(0.2, [("base", "mast", shift(9.0))]))  # a fixed link sent as moving
    tf.add_message(tf_message(0.2, [("mast", "camera", shift(9.0))]), static=True)  # a moving one as fixed
    assert tf.refused == 3
    assert tf.lookup("base", "camera", at=0.1)[0, 3] == 1.5  # the chain as the robot publishes it
