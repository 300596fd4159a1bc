"""The robot's pose in the map as its services see it: odometry by stamp composed with map->odom from tf."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from bus.admission import StampGate
from bus.rosmsg import pose_matrix, to_seconds, yaw_of
from bus.tfbuffer import TfBuffer

EPS = 1e-6
HISTORY = 500


class PoseTracker:
    """Keeps odometry poses by stamp and the latest transforms; answers T_map_base at a stamp."""

    def __init__(self, on_restart: Callable[[], None] | None = None, gate: StampGate | None = None) -> None:
        self.tf = TfBuffer()
        self._poses: list[tuple[float, np.ndarray]] = []
        self._lock = threading.Lock()
        self._arrived = threading.Condition(self._lock)
        self._on_restart = on_restart
        self.gate = gate
        self.refused = 0  # odometry refused: a bad stamp or pose, ahead of the clock, or stale

    def on_odom(self, msg: Any) -> None:
        """Store one nav_msgs/Odometry. A pose older than the last one means odometry restarted, if the clock went
        back too (with a gate fed by /clock; a stale pose is refused otherwise). One whose stamp is negative or
        ahead of the clock, or whose pose is no rigid transform, is refused and counted."""
        t = to_seconds(msg.header.stamp)
        if self.gate is not None and self.gate.refusal(t) is not None:
            self.refused += 1
            return
        try:
            T = pose_matrix(msg.pose.pose)
        except ValueError:  # a zero quaternion
            T = None
        if T is None or not (np.isfinite(T).all() and np.isfinite(t) and t >= 0):
            self.refused += 1
            return
        restarted = False
        with self._lock:
            if self._poses and t < self._poses[-1][0] - EPS:
                if self.gate is not None and not self.gate.went_back_before(self._poses[-1][0] - EPS):
                    self.refused += 1
                    return
                self._poses.clear()
                restarted = True
            self._poses.append((t, T))
            del self._poses[:-HISTORY]
            self._arrived.notify_all()
        if restarted and self._on_restart is not None:
            self._on_restart()

    def on_tf(self, msg: Any, static: bool = False) -> None:
        """Store the transforms of a tf2_msgs/TFMessage."""
        self.tf.add_message(msg, static)
        with self._arrived:
            self._arrived.notify_all()

    def _reached(self, t: float) -> bool:
        """Whether odometry and map->odom have both reached stamp t (call with the lock held)."""
        if not self._poses or self._poses[-1][0] < t - EPS:
            return False
        newest = self.tf.newest_stamp("odom")
        return newest is not None and newest >= t - EPS

    def newest_odom(self) -> float:
        """The stamp of the newest odometry kept (-inf before any)."""
        with self._lock:
            return self._poses[-1][0] if self._poses else -np.inf

    def wait_until(self, t: float, timeout: float) -> bool:
        """Block until odometry and map->odom stamped at t or later have arrived (False on timeout)."""
        with self._arrived:
            return self._arrived.wait_for(lambda: self._reached(t), timeout)

    def pose_at(self, t: float) -> np.ndarray | None:
        """T_map_base at stamp t once odometry and map->odom have both reached it (each the last one not after
        t): never a newer or older map->odom than the stamp's, whichever topic the bus delivered first."""
        with self._lock:
            if not self._reached(t):
                return None
            T_odom_base = next((T for s, T in reversed(self._poses) if s <= t + EPS), self._poses[0][1])
        T_map_odom = self.tf.lookup("map", "odom", at=t)  # moved by the layout fixes
        return None if T_map_odom is None else T_map_odom @ T_odom_base

    def latest(self) -> np.ndarray | None:
        """The newest T_map_base: at the newest stamp that odometry and map->odom have both reached."""
        with self._lock:
            newest = self.tf.newest_stamp("odom")
            if not self._poses or newest is None:
                return None
            t = min(self._poses[-1][0], newest)
        return self.pose_at(t)

    def latest_planar(self) -> tuple[float, float, float] | None:
        """The newest (x, y, yaw) in the map."""
        T = self.latest()
        return None if T is None else (float(T[0, 3]), float(T[1, 3]), yaw_of(T))
