"""The planner's Executor over the bus: the bridge's base controller, manipulation, mapping's maps and barrier."""

from __future__ import annotations

import threading
import time

import numpy as np

from bus.admission import StampGate
from bus.client import StackClient
from bus.liveliness import TokenWatch
from bus.motion import Motion
from bus.posetrack import PoseTracker
from bus.rosmsg import to_seconds
from bus.session import Bus, ServiceFailed
from schemas import registry
from schemas.registry import ServiceName, TopicName
from schemas.types import new
from services.mapping.messages import (
    SemanticLayers,
    grid_spec,
    places_from_response,
    semantic_layers,
    tracks_from_msgs,
)
from services.mapping.places import PlaceEvidence
from services.planner.episode import SETTLE_SECONDS
from services.planner.evidence import Observation, Recollection
from services.planner.layout import HomeLayout
from services.planner.settings import PlannerSettings
from world.geometry import pose_xyz_yaw

OCCUPIED = 65


class DependencyLost(ServiceFailed):
    """A process of the stack was down, or went down, during a question."""

    def __init__(self, down: list[str], everyone: bool = False) -> None:
        self.down = down
        super().__init__("every other process went away at once: the router went down" if everyone else
                         f"{', '.join(down)} {'is' if len(down) == 1 else 'are'} down or went down during the "
                         f"question")


def observation_of(layers: SemanticLayers) -> Observation:
    """The planner's evidence from a live semantic map's layers (their tracks count by mapping's settings)."""
    return Observation(layers.spec, layers.coverage, layers.probs, tuple(tracks_from_msgs(layers.tracks)),
                       layers.containment_margin)


class BusExecutor:
    """Runs an episode's primitives on the distributed stack, waiting on mapping's barrier after each."""

    def __init__(self, bus: Bus, settings: PlannerSettings, layout: HomeLayout) -> None:
        self.bus, self.settings, self.layout = bus, settings, layout
        self.client = StackClient(bus)
        self.gate = StampGate(settings.bus.max_stamp_lead_s)
        self.poses = PoseTracker(gate=self.gate)
        self.clock = 0.0
        self._lock = threading.Lock()
        self.watch = TokenWatch(bus, [p for p in registry.SERVICE_PROCESSES if p != bus.process])
        self.mark = self.watch.mark()
        bus.subscribe(TopicName.ODOM, lambda s: self.poses.on_odom(s.msg))
        bus.subscribe(TopicName.TF, lambda s: self.poses.on_tf(s.msg))
        bus.subscribe(TopicName.CLOCK, self._on_clock)
        dock = layout.scene.dock
        self.dock = pose_xyz_yaw(dock.x, dock.y, 0.0, dock.yaw)

    def _on_clock(self, sample) -> None:
        t = to_seconds(sample.msg.clock)
        self.gate.on_clock(t)
        with self._lock:
            self.clock = t  # the latest, not the largest: a restarted or reset simulation starts again at 0

    def _barrier(self, t: float) -> None:
        """Mapping has integrated everything up to t, and the odometry of that moment has reached us too."""
        deadline = time.monotonic() + self.settings.barrier_timeout
        while (why := self.client.try_integrated(t, min(self.settings.watch_period, self._left(deadline)))):
            self.check_dependencies()
            if self._left(deadline) <= 0:
                raise ServiceFailed(f"mapping/wait_integrated: {why}")
        period = self.settings.laser_period
        last_scan = t - (t % period) if t % period > 1e-6 else t
        if not self.poses.wait_until(last_scan - 1e-6, self.settings.barrier_timeout):
            raise ServiceFailed(f"no odometry up to {last_scan:.3f} s reached the planner")

    @staticmethod
    def _left(deadline: float) -> float:
        return max(deadline - time.monotonic(), 0.0)

    def check_dependencies(self) -> None:
        """Raise DependencyLost if a process of the stack is down or went down since this task began."""
        if down := self.watch.lost_since(self.mark):
            raise DependencyLost(down, everyone=set(down) == self.watch.expected)

    def begin(self, task_id: str) -> float:
        """Start mapping's task at the dock and let a little sim time pass (lockstep: a step)."""
        self.mark = self.watch.mark()
        self.check_dependencies()  # a question is not started on a stack that misses a process
        self.client.begin_task(self.settings.home, task_id, self.dock)
        try:
            resp = self.bus.call(ServiceName.SIM_STEP, new(f"{registry.STEP_SIM}_Request", duration=SETTLE_SECONDS), 60)
            t = to_seconds(resp.end_time)
        except ServiceFailed:  # realtime mode: time runs by itself
            with self._lock:
                t = self.clock + SETTLE_SECONDS
        self._barrier(t)
        return t - SETTLE_SECONDS

    def base_pose(self) -> tuple[float, float, float]:
        """Odometry's latest pose in the map (the dock before the first scan)."""
        pose = self.poses.latest_planar()
        if pose is None:
            d = self.layout.scene.dock
            return d.x, d.y, d.yaw
        return pose

    def occupancy(self) -> tuple[object, np.ndarray]:
        """The live occupancy grid from mapping."""
        occ = self.client.get_map("occupancy").occupancy
        spec = grid_spec(occ.info)
        return spec, np.asarray(occ.data).reshape(spec.shape) >= OCCUPIED

    def _motion(self, m) -> Motion:
        self._barrier(m.end_time)
        return Motion(m.success, m.message, m.end_time, m.distance, m.turned, m.door_angle)

    def navigate(self, waypoints: list[tuple[float, float, float]]) -> Motion:
        """The bridge's base controller along a path."""
        return self._motion(self.client.follow_path(waypoints))

    def arm(self, primitive: str, container: str = "", max_angle: float = 0.0) -> Motion:
        """The manipulation service."""
        return self._motion(self.client.arm_primitive(primitive, container, max_angle))

    def observe(self) -> Observation:
        """The live semantic map's evidence (its tracks are those that count by mapping's settings)."""
        return observation_of(semantic_layers(self.client.get_map("semantic").semantic))

    def memorial(self) -> Recollection | None:
        """The home's memorial map for the policy's λ (None without memory or before any task)."""
        lam = self.settings.policy.decay_lambda
        if lam >= 1.0:
            return None
        layers = semantic_layers(self.client.get_map("memorial", lam).semantic)
        return Recollection(layers.probs, layers.tasks) if layers.tasks > 0 else None

    def places(self) -> PlaceEvidence | None:
        """The home's place evidence from mapping, forgetting at the policy's `place_decay`."""
        lam = self.settings.policy.place_decay
        evidence = places_from_response(self.client.get_places(lam), lam)
        missing = sorted(set(self.layout.viewpoints) - set(evidence.receptacles))
        if missing:
            raise ServiceFailed(f"mapping/get_places: its home has no receptacles {missing}: not the planner's home")
        return evidence

    def approach_pose(self, container: str) -> tuple[float, float, float] | None:
        """Where the base stands to open a door."""
        return self.layout.approach_pose(container)

    def finish(self, meta: dict) -> int:
        """Store the task in the home's memory."""
        return self.client.finish_task(meta)
