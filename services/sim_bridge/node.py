"""The sim_bridge node: runs the sim core in its own thread and speaks Zenoh for it."""

from __future__ import annotations

import json
import logging
import math
import os
import queue
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any

import numpy as np

from bus.node import publish_state
from bus.rosmsg import rotation, tf_message, time_msg, to_seconds, yaw_of
from bus.session import Bus
from schemas import registry
from schemas.registry import ServiceName, TopicName
from schemas.types import new
from services.sim_bridge import messages
from services.sim_bridge.core import LASERS, JobResult, Readings, SimCore
from services.sim_bridge.settings import SimBridgeSettings
from services.sim_bridge.worldfile import WorldFileError, load_world, save_world
from world.arrangement import Arrangement, arrangement_from_dict, sample_arrangement
from world.robot import BASE_LINK, urdf_path
from world.scene import Scene, load_scene, scene_from_dict, scene_yaml

log = logging.getLogger(__name__)

SENSOR_TOPICS = (
    TopicName.SCAN_FRONT, TopicName.SCAN_REAR, TopicName.CAMERA_COLOR, TopicName.CAMERA_DEPTH, TopicName.CAMERA_LABELS,
    TopicName.CAMERA_INFO, TopicName.JOINT_STATES, TopicName.TF, TopicName.TF_STATIC, TopicName.CLOCK,
    TopicName.ROBOT_DESCRIPTION, TopicName.SIM_SCENE, TopicName.SIM_TRUTH,
)
COMMAND_DEADLINE = 900.0  # s of wall time a service call may wait for its command
MAX_DOCUMENT = 1_000_000  # characters of a scene (YAML) or an arrangement (JSON) in a reset request
MAX_LAG = 0.5  # s: a realtime loop further behind than this stops trying to catch up


def waypoints_of(path: Any) -> np.ndarray:
    """(x, y, yaw) rows of a nav_msgs/Path."""
    rows = [(p.pose.position.x, p.pose.position.y, yaw_of(rotation(p.pose.orientation))) for p in path.poses]
    if not rows:
        raise ValueError("the path has no poses")
    return np.array(rows)


class SimBridgeNode:
    """Owns the sim core; commands from service threads run in the sim thread between steps."""

    def __init__(self, bus: Bus, settings: SimBridgeSettings, stop: threading.Event) -> None:
        self.bus, self.settings, self.stop = bus, settings, stop
        self.core = SimCore(settings.core(), *self._home())
        lossless = settings.mode == "lockstep"  # the planner's barrier waits for every sample
        self.pubs = {name: bus.publisher(name, lossless) for name in SENSOR_TOPICS}
        self.inbox: queue.Queue[Callable[[], None]] = queue.Queue()
        self.wake = threading.Event()
        self.steps_wanted = 0
        self.step_waiters: list[Future] = []
        self._publish_static()
        for name, handler in {
            ServiceName.SIM_RESET: self._on_reset, ServiceName.SIM_STEP: self._on_step,
            ServiceName.FOLLOW_PATH: self._on_follow_path,
            ServiceName.FOLLOW_JOINT_TRAJECTORY: self._on_trajectory, ServiceName.GRIPPER_COMMAND: self._on_gripper,
            ServiceName.DOOR_GRASP: self._on_door_grasp,
        }.items():
            bus.serve(name, handler)
        self.thread = threading.Thread(target=self._loop, name="sim", daemon=True)
        self.thread.start()

    # ------------------------------------------------------------------ sim thread

    def _loop(self) -> None:
        try:
            self._run()
        except Exception:
            # A broken simulation must not leave callers waiting: die, and the process manager restarts us.
            log.exception("the simulation loop failed; exiting")
            os._exit(1)

    def _run(self) -> None:
        lockstep = self.settings.mode == "lockstep"
        anchor_wall, anchor_sim = time.monotonic(), self.core.time
        while not self.stop.is_set():
            self._drain_inbox()
            if lockstep and not self.core.busy and self.steps_wanted <= 0:
                self.wake.wait(0.5)
                self.wake.clear()
                continue
            readings = self.core.step()
            if self.steps_wanted > 0:
                self.steps_wanted -= 1
                if self.steps_wanted == 0:
                    self._release_step_waiters()
            self._publish(readings)
            if not lockstep:
                ahead = (self.core.time - anchor_sim) - (time.monotonic() - anchor_wall)
                if ahead > 0:
                    time.sleep(ahead)  # realtime pacing: sim time follows the wall clock
                elif ahead < -MAX_LAG:
                    anchor_wall, anchor_sim = time.monotonic(), self.core.time

    def _drain_inbox(self) -> None:
        while True:
            try:
                fn = self.inbox.get_nowait()
            except queue.Empty:
                return
            fn()

    def _release_step_waiters(self) -> None:
        for fut in self.step_waiters:
            fut.set_result(JobResult(True, "stepped", self.core.time))
        self.step_waiters.clear()

    def in_sim(self, fn: Callable[[SimCore, Future], None]) -> Future:
        """Run fn(core, future) in the sim thread; the future resolves when the command ends."""
        fut: Future = Future()

        def run() -> None:
            try:
                fn(self.core, fut)
            except Exception as exc:  # noqa: BLE001 - goes back to the service caller
                fut.set_exception(exc)

        self.inbox.put(run)
        self.wake.set()
        return fut

    # ------------------------------------------------------------------ publishing

    def _publish_static(self) -> None:
        t = self.core.time
        self.pubs[TopicName.ROBOT_DESCRIPTION].publish(new(registry.STRING, data=urdf_path().read_text()))
        self.pubs[TopicName.SIM_SCENE].publish(new(registry.STRING, data=scene_yaml(self.core.sim.scene)))
        self.pubs[TopicName.TF_STATIC].publish(tf_message(t, self.core.link_transforms(moving=False)))

    def _publish(self, r: Readings) -> None:
        core, t = self.core, r.time
        if r.clock:
            self.pubs[TopicName.CLOCK].publish(messages.clock(t))
        if r.scans is not None:
            for topic, ranges in r.scans.items():
                self.pubs[topic].publish(messages.laser_scan(t, LASERS[topic], ranges, core.laser_spec))
        if r.joints or r.camera is not None:  # the arm's transforms of a frame's instant come first
            self.pubs[TopicName.JOINT_STATES].publish(messages.joint_state(t, *core.joint_state()))
            self.pubs[TopicName.TF].publish(tf_message(t, core.link_transforms(moving=True)))
        if r.camera is not None:
            for topic, msg in messages.camera_images(t, r.camera).items():
                self.pubs[topic].publish(msg)
            self.pubs[TopicName.CAMERA_INFO].publish(messages.camera_info(t, core.camera_spec))
        if r.truth:
            sim = core.sim
            truth = messages.sim_truth(t, sim.scene.name, sim.arrangement, sim.robot.frame_pose(BASE_LINK),
                                       sim.door_angles())
            self.pubs[TopicName.SIM_TRUTH].publish(truth)

    # ------------------------------------------------------------------ services

    def _wait(self, fut: Future) -> JobResult:
        """The command's result; a failure if the process stops or the command outlives its deadline (every
        controller has its own timeout, far shorter: this one only keeps a stuck command from holding the
        service for ever)."""
        deadline = time.monotonic() + COMMAND_DEADLINE
        while True:
            try:
                return fut.result(timeout=1.0)
            except TimeoutError:
                if self.stop.is_set():
                    return JobResult(False, "sim_bridge is shutting down", self.core.time)
                if time.monotonic() > deadline:
                    return JobResult(False, f"no result within {COMMAND_DEADLINE:.0f} s", self.core.time)

    def _home(self) -> tuple[Scene, Arrangement | None]:
        """The home to start in: the world file's if there is a readable one, else the settings'."""
        path = self.settings.world_file
        if path is not None and path.exists():
            try:
                scene, arrangement = load_world(path)
            except WorldFileError as exc:
                log.warning("%s; starting from %s instead", exc, self.settings.scene_file)
            else:
                log.info("back in the home of %s: scene %s, arrangement seed %s", path, scene.name,
                         arrangement.seed if arrangement is not None else None)
                return scene, arrangement
        scene = load_scene(self.settings.scene_file)
        seed = self.settings.arrangement_seed
        return scene, None if seed is None else sample_arrangement(scene, seed)

    def _on_reset(self, req: Any) -> Any:
        if max(len(req.scene_yaml), len(req.arrangement_json)) > MAX_DOCUMENT:
            raise ValueError(f"a scene or arrangement of more than {MAX_DOCUMENT} characters is refused")
        scene: Scene | None = scene_from_dict(_yaml(req.scene_yaml), "request") if req.scene_yaml else None
        arrangement: Arrangement | None = (
            arrangement_from_dict(json.loads(req.arrangement_json), "request") if req.arrangement_json else None
        )

        def reset(core: SimCore, fut: Future) -> None:
            new_scene = scene or core.sim.scene
            new_arr = arrangement if req.arrangement_json else core.sim.arrangement
            if new_arr is not None and new_arr.scene_name != new_scene.name:
                raise ValueError(f"arrangement is for scene {new_arr.scene_name!r}, not {new_scene.name!r}")
            core.reset(new_scene, new_arr)
            if self.settings.world_file is not None:
                try:
                    save_world(self.settings.world_file, new_scene, new_arr)
                except OSError as exc:  # the home is loaded; only a restart would forget it
                    log.warning("cannot keep the home in %s: %s", self.settings.world_file, exc)
            self._publish_static()
            fut.set_result(JobResult(True, f"loaded {new_scene.name}", core.time))

        result = self._wait(self.in_sim(reset))
        publish_state(self.bus, "ready", result.message)
        return new(f"{registry.RESET_SIM}_Response", success=result.success, message=result.message,
                   end_time=time_msg(result.end_time))

    def _on_step(self, req: Any) -> Any:
        if self.settings.mode != "lockstep":
            raise ValueError("sim/step works in lockstep mode only (set IQA_SIM_BRIDGE_MODE=lockstep)")
        if not (math.isfinite(req.duration) and 0 <= req.duration <= self.settings.max_step_s):
            raise ValueError(f"duration must be in [0, {self.settings.max_step_s:g}] s, got {req.duration}")

        def step(core: SimCore, fut: Future) -> None:
            n = int(round(req.duration / core.dt))
            if n == 0:
                fut.set_result(JobResult(True, "stepped", core.time))
                return
            self.steps_wanted += n
            self.step_waiters.append(fut)

        result = self._wait(self.in_sim(step))
        return new(f"{registry.STEP_SIM}_Response", success=result.success, message=result.message,
                   end_time=time_msg(result.end_time))

    def _on_follow_path(self, req: Any) -> Any:
        waypoints = waypoints_of(req.path)
        if req.path.header.frame_id not in ("", "map"):
            raise ValueError(f"path frame must be map (the home's fixed frame), got {req.path.header.frame_id!r}")
        fut_result = self._wait(self.in_sim(
            lambda core, fut: core.follow_path(waypoints, req.max_linear_speed, req.max_angular_speed,
                                               fut.set_result)))
        v = fut_result.values
        return new(f"{registry.FOLLOW_PATH}_Response", success=fut_result.success, message=fut_result.message,
                   end_time=time_msg(fut_result.end_time), distance_travelled=float(v.get("distance", 0.0)),
                   angle_turned=float(v.get("turned", 0.0)))

    def _on_trajectory(self, req: Any) -> Any:
        traj = req.trajectory
        if not traj.points:
            raise ValueError("the trajectory has no points")
        times = np.array([to_seconds(p.time_from_start) for p in traj.points])
        positions = np.array([np.asarray(p.positions, dtype=float) for p in traj.points])
        if positions.shape[1] != len(traj.joint_names):
            raise ValueError(f"each point needs {len(traj.joint_names)} positions")
        result = self._wait(self.in_sim(
            lambda core, fut: core.follow_trajectory(list(traj.joint_names), times, positions,
                                                     req.goal_tolerance, fut.set_result)))
        final = np.asarray(result.values.get("positions", np.zeros(0)), dtype=float)
        return new(f"{registry.FOLLOW_JOINT_TRAJECTORY}_Response", success=result.success, message=result.message,
                   end_time=time_msg(result.end_time), final_positions=final)

    def _on_gripper(self, req: Any) -> Any:
        result = self._wait(self.in_sim(lambda core, fut: core.move_gripper(req.opening, fut.set_result)))
        return new(f"{registry.SET_GRIPPER}_Response", success=result.success, message=result.message,
                   end_time=time_msg(result.end_time), final_opening=float(result.values.get("opening", 0.0)))

    def _on_door_grasp(self, req: Any) -> Any:
        def act(core: SimCore, fut: Future) -> None:
            fut.set_result(core.grasp_door(req.container) if req.grasp else core.release_door())

        result = self._wait(self.in_sim(act))
        return new(f"{registry.DOOR_GRASP}_Response", success=result.success, message=result.message,
                   end_time=time_msg(result.end_time), door_angle=float(result.values.get("door_angle", 0.0)))


def _yaml(text: str) -> Any:
    import yaml

    return yaml.safe_load(text)


def setup(settings: SimBridgeSettings) -> Callable[[Bus, threading.Event], None]:
    """The node setup for `bus.node.run_node`."""

    def run(bus: Bus, stop: threading.Event) -> None:
        node = SimBridgeNode(bus, settings, stop)
        publish_state(bus, "ready", f"{settings.mode} mode, scene {node.core.sim.scene.name}")

    return run
