"""Typed calls to the stack's services (sim, base, mapping, manipulation) for clients of the bus."""

from __future__ import annotations

import json
from collections.abc import Iterable
from typing import Any

import numpy as np

from bus.motion import Motion
from bus.paths import path_msg
from bus.rosmsg import pose_msg, time_msg, to_seconds
from bus.session import Bus, ServiceFailed
from schemas import registry
from schemas.registry import ServiceName
from schemas.types import new


def _req(service_type: str, **fields: Any) -> Any:
    return new(f"{service_type}_Request", **fields)


class StackClient:
    """One process's handle on the stack's services."""

    def __init__(self, bus: Bus, timeout: float = 300.0) -> None:
        self.bus = bus
        self.timeout = timeout

    def reset(self, scene_yaml: str = "", arrangement: dict | None = None) -> float:
        """Load a scene (YAML text, empty = keep) and an arrangement (dict, None = keep); returns sim time."""
        arr = json.dumps(arrangement) if arrangement is not None else ""
        req = _req(registry.RESET_SIM, scene_yaml=scene_yaml, arrangement_json=arr)
        resp = self.bus.call(ServiceName.SIM_RESET, req, self.timeout)
        return to_seconds(resp.end_time)

    def follow_path(self, points: Iterable[tuple[float, float, float]], vmax: float = 0.5,
                    wmax: float = 1.5) -> Motion:
        """Drive the base through (x, y, yaw) poses in the map frame."""
        resp = self.bus.call(ServiceName.FOLLOW_PATH, _req(registry.FOLLOW_PATH, path=path_msg(list(points)),
                             max_linear_speed=vmax, max_angular_speed=wmax), self.timeout)
        return Motion(resp.success, resp.message, to_seconds(resp.end_time), resp.distance_travelled,
                      resp.angle_turned)

    def arm_primitive(self, primitive: str, container: str = "", max_angle: float = 0.0) -> Motion:
        """Run an arm primitive (scan_*, home, open, close) through the manipulation service; an opening goes
        no wider than `max_angle` (rad) if it is positive."""
        resp = self.bus.call(ServiceName.ARM_PRIMITIVE, _req(registry.ARM_PRIMITIVE, primitive=primitive,
                             container=container, max_angle=float(max_angle)), self.timeout)
        return Motion(resp.success, resp.message, to_seconds(resp.end_time), door_angle=float(resp.door_angle))

    def begin_task(self, home: str, task_id: str, T_map_dock: np.ndarray) -> int:
        """Start a task at the dock; returns the number of finished tasks in the home's memory."""
        resp = self.bus.call(ServiceName.BEGIN_TASK, _req(registry.BEGIN_TASK, home=home, task_id=task_id,
                             dock_pose=pose_msg(T_map_dock)), self.timeout)
        return int(resp.finished_tasks)

    def finish_task(self, meta: dict | None = None) -> int:
        """Store the task's semantic map in memory; returns its sequence number."""
        resp = self.bus.call(ServiceName.FINISH_TASK, _req(registry.FINISH_TASK, meta_json=json.dumps(meta or {})),
                             self.timeout)
        return int(resp.task_seq)

    def wait_integrated(self, t: float, timeout: float = 30.0) -> None:
        """Block until mapping has integrated everything stamped up to t (the sim-time barrier)."""
        message = self.try_integrated(t, timeout)
        if message is not None:
            raise ServiceFailed(f"mapping/wait_integrated: {message}")

    def try_integrated(self, t: float, timeout: float) -> str | None:
        """Wait up to `timeout` for mapping's barrier at t: None once passed, else mapping's reason."""
        resp = self.bus.call(ServiceName.WAIT_INTEGRATED, _req(registry.WAIT_INTEGRATED, stamp=time_msg(t),
                             timeout=timeout), timeout + 5.0)
        return None if resp.success else str(resp.message)

    def get_places(self, decay_lambda: float = 0.0) -> Any:
        """The home's place evidence response, forgetting `decay_lambda` per task (0: mapping's default)."""
        req = _req(registry.GET_PLACES, decay_lambda=decay_lambda)
        return self.bus.call(ServiceName.GET_PLACES, req, self.timeout)

    def get_map(self, kind: str, decay_lambda: float = 0.0) -> Any:
        """The latest map response of a kind (occupancy, semantic, memorial)."""
        req = _req(registry.GET_MAP, kind=kind, decay_lambda=decay_lambda)
        return self.bus.call(ServiceName.MAP_GET, req, self.timeout)
