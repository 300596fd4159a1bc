"""The mapping node: scans, detections and depth in; odometry, tf and maps out; the home's memory."""

from __future__ import annotations

import json
import logging
import math
import threading
import time
from collections import OrderedDict
from typing import Any

import numpy as np

from bus.admission import Refusals, StampGate, drop_stamped_after
from bus.node import publish_state
from bus.rosmsg import camera_matrix, image_array, pose_matrix, tf_message, time_msg, to_seconds
from bus.session import Bus, ReceivedSample
from bus.tfbuffer import TfBuffer
from schemas import registry
from schemas.registry import ServiceName, TopicName
from schemas.types import new
from services.mapping import messages
from services.mapping.admission import (
    ScanPairs,
    depth_refusal,
    detections_refusal,
    finite_depth,
    scan_refusal,
)
from services.mapping.core import MappingCore, Scan, home_grids
from services.mapping.places import PLACE_DECAY, PlaceEvidence, evidence_of, found_record
from services.mapping.settings import MappingSettings
from services.mapping.store import MemoryStore
from services.perception.messages import detections_from_msg
from world.geometry import pose_xyz_yaw
from world.robot import BASE_LINK as BASE
from world.robot import LASER_FRONT_LINK, LASER_REAR_LINK
from world.scene import load_scene, scene_solids
from world.vocabulary import CLASS_NAMES

log = logging.getLogger(__name__)

PENDING = 20  # camera stamps kept while waiting for their other half
MAX_META = 65_536  # characters of a finished task's meta (JSON)
MAX_TEXT = 256  # characters of a task id
MAX_WAIT = 300.0  # s: the longest sim-time barrier wait
PLACE_DECAYS = 8  # place evidence kept up to date for this many decays (the least recently asked is dropped)


class MappingNode:
    """Owns the mapping core and the memorial store; all core access is under one lock."""

    def __init__(self, bus: Bus, settings: MappingSettings) -> None:
        self.bus, self.settings = bus, settings
        home = load_scene(settings.home_file)
        self.layout = scene_solids(home)  # doors closed: what the lasers see of the home that never moves
        self.dock = pose_xyz_yaw(home.dock.x, home.dock.y, 0.0, home.dock.yaw)
        self.receptacles = tuple(r.name for r in home.receptacles)
        self.places: OrderedDict[float, PlaceEvidence] = OrderedDict()  # per decay, updated as tasks finish
        self.core_settings = settings.core()  # the core's plain model, copied once
        self.semantic_spec, self.occupancy_spec = home_grids(self.core_settings, home.room.size_x, home.room.size_y)
        settings.memory.store.parent.mkdir(parents=True, exist_ok=True)
        self.store = MemoryStore(settings.memory.store, shared=True)  # used under self.lock only
        self.store.add_home(settings.home, self.semantic_spec, len(CLASS_NAMES))
        for lam in settings.memory.tracked_lambdas:
            self.store.track(settings.home, lam, settings.memory.decay_mode)
        self.lock = threading.RLock()
        self.integrated = threading.Condition(self.lock)
        self.tf = TfBuffer()
        self.core: MappingCore | None = None
        self.scans = ScanPairs((LASER_FRONT_LINK, LASER_REAR_LINK), PENDING)
        self.gate = StampGate(settings.bus.max_stamp_lead_s)
        self.refused = Refusals(log)
        self.image_size: tuple[int, int] | None = None
        self.frames: OrderedDict[float, dict[str, Any]] = OrderedDict()
        self.camera_k: np.ndarray | None = None
        self.task_id = ""
        self.last_publish: dict[str, float] = {}
        published = (TopicName.ODOM, TopicName.TF, TopicName.MAP_OCCUPANCY, TopicName.MAP_SEMANTIC,
                     TopicName.MAP_MEMORIAL)
        # map->odom on tf blocks rather than drops: perception and the planner pair each stamp with it, and a
        # lockstep barrier waits for that stamp (a router queue full of blocking camera images to perception
        # would otherwise drop it, and the episode would stall with no frame integrated)
        self.pubs = {t: bus.publisher(t, lossless=t == TopicName.TF) for t in published}
        bus.subscribe(TopicName.TF_STATIC, self._on_tf_static)
        for topic in registry.LASER_TOPICS:
            bus.subscribe(topic, self._on_scan)
        bus.subscribe(TopicName.CAMERA_DEPTH, lambda s: self._on_frame_part(s, "depth"))
        bus.subscribe(TopicName.DETECTIONS, lambda s: self._on_frame_part(s, "detections"))
        bus.subscribe(TopicName.CAMERA_INFO, self._on_info)
        bus.subscribe(TopicName.CLOCK, self._on_clock)
        bus.serve(ServiceName.MAP_GET, self._on_get_map)
        bus.serve(ServiceName.BEGIN_TASK, self._on_begin)
        bus.serve(ServiceName.FINISH_TASK, self._on_finish)
        bus.serve(ServiceName.WAIT_INTEGRATED, self._on_wait)
        bus.serve(ServiceName.GET_PLACES, self._on_get_places)
        self._publish_memorial(0.0)

    # ------------------------------------------------------------------ inputs

    def _on_tf_static(self, sample: ReceivedSample) -> None:
        self.tf.add_message(sample.msg, static=True)
        with self.lock:
            if self.core is not None:
                return
            mounts = {}
            for frame in (LASER_FRONT_LINK, LASER_REAR_LINK):
                T = self.tf.lookup(BASE, frame)
                if T is None:
                    return
                mounts[frame] = T
            self.core = MappingCore(self.core_settings, self.semantic_spec, self.occupancy_spec, mounts, self.dock,
                                   self.layout)
            self._begin(self.dock, "startup")
            log.info("laser mounts known; odometry starts at the dock %s", self.dock[:2, 3])

    def _on_clock(self, sample: ReceivedSample) -> None:
        t = to_seconds(sample.msg.clock)
        if self.gate.on_clock(t):  # a reset: half frames stamped after the new time are the old run's
            with self.lock:
                drop_stamped_after(self.frames, t)

    def _on_info(self, sample: ReceivedSample) -> None:
        k = camera_matrix(sample.msg)
        if k is None or not sample.msg.width:
            self.refused.add(f"{TopicName.CAMERA_INFO}: intrinsics not finite or positive")
            return
        self.camera_k = k
        self.image_size = (int(sample.msg.height), int(sample.msg.width))

    def _on_scan(self, sample: ReceivedSample) -> None:
        msg = sample.msg
        t = to_seconds(msg.header.stamp)
        if (why := self.gate.refusal(t) or scan_refusal(msg, self.scans.lasers)) is not None:
            self.refused.add(f"scan: {why}")
            return
        angles = msg.angle_min + msg.angle_increment * np.arange(len(msg.ranges))
        scan = Scan(np.asarray(msg.ranges, dtype=np.float32), angles, float(msg.range_max))
        with self.lock:
            if self.core is None:
                return
            for stamp, parts in self.scans.add(t, msg.header.frame_id, scan):
                self._integrate_scans(stamp, parts)

    def _integrate_scans(self, t: float, parts: dict[str, Scan]) -> None:
        anchors = len(self.core.anchors)
        est = self.core.add_scans(t, parts)
        if len(self.core.anchors) > anchors:
            _, hint, found = self.core.anchors[-1]
            log.info("re-anchored at (%.2f, %.2f, %.2f): the scans do not fit the start pose (%.2f, %.2f, %.2f) "
                     "and fit there (%.0f%% of points; the next best pose %.0f%%)", *found.pose, *hint,
                     100 * found.inliers, 100 * found.runner_up)
        stamp_tf = [("map", "odom", est.T_map_odom), ("odom", BASE, est.T_odom_base)]
        self.pubs[TopicName.TF].publish(tf_message(t, stamp_tf))
        self.pubs[TopicName.ODOM].publish(messages.odometry_msg(t, est.T_odom_base, *est.velocity))
        self._drain_frames()
        self.integrated.notify_all()
        self._maybe_publish(TopicName.MAP_OCCUPANCY)

    def _on_frame_part(self, sample: ReceivedSample, part: str) -> None:
        msg = sample.msg
        t = to_seconds(msg.header.stamp)
        why = self.gate.refusal(t) or (detections_refusal(msg, len(CLASS_NAMES)) if part == "detections"
                                       else depth_refusal(msg, self.image_size))
        if why is not None:
            self.refused.add(f"{part}: {why}")
            return
        with self.lock:
            self.frames.setdefault(t, {})[part] = msg
            while len(self.frames) > PENDING:
                dropped = min(self.frames)
                del self.frames[dropped]
                log.warning("camera frame %.3f dropped: its detections or depth never came", dropped)
            self._drain_frames()

    def _drain_frames(self) -> None:
        """Integrate complete camera frames strictly in stamp order (as the in-process path does): a frame
        waits for every older one, which the pending limit drops if its other half never comes."""
        if self.core is None or self.camera_k is None:
            return
        # both halves come in stamp order, so a half frame older than a whole one will never be whole
        newest_whole = max((t for t, parts in self.frames.items() if len(parts) == 2), default=-math.inf)
        for t in sorted(self.frames):
            parts = self.frames[t]
            if "depth" not in parts or "detections" not in parts:
                if t > newest_whole:
                    break
                del self.frames[t]
                self.refused.add("half camera frame: its other half never came")
                continue
            del self.frames[t]
            det_msg = parts["detections"]
            try:
                depth = image_array(parts["depth"])
            except ValueError as exc:
                log.warning("bad depth image at %.3f: %s", t, exc)
                continue
            self.core.add_frame(t, detections_from_msg(det_msg), pose_matrix(det_msg.camera_pose),
                                finite_depth(depth), self.camera_k)
            self.integrated.notify_all()
            self._maybe_publish(TopicName.MAP_SEMANTIC)

    # ------------------------------------------------------------------ outputs

    def _maybe_publish(self, kind: str, force: bool = False) -> None:
        """Publish one map (occupancy after scans, semantic after frames), at most map_rate_hz each."""
        now = time.monotonic()
        if not force and now - self.last_publish.get(kind, 0.0) < 1.0 / self.settings.map_rate_hz:
            return
        self.last_publish[kind] = now
        if kind == TopicName.MAP_OCCUPANCY:
            self.pubs[kind].publish(self._occupancy_msg(max(self.core.last_scan_t, 0.0)))
        else:
            self.pubs[kind].publish(self._semantic_msg(self._semantic_stamp()))

    def _semantic_stamp(self) -> float:
        """The semantic map is as new as the last camera frame it integrated."""
        return max(self.core.last_frame_t, 0.0)

    def _occupancy_msg(self, t: float) -> Any:
        return messages.occupancy_msg(t, self.occupancy_spec, self.core.occupancy.to_msg_data())

    def _semantic_msg(self, t: float) -> Any:
        return messages.semantic_msg(messages.live_layers(self.core.semantic, self.settings.home,
                                                          self.store.count(self.settings.home), t))

    def memorial(self, lam: float | None = None) -> np.ndarray:
        """The home's memorial map for a λ (default: the configured one)."""
        mem = self.settings.memory
        return self.store.memorial(self.settings.home, lam or mem.decay_lambda, mem.decay_mode)

    def _memorial_msg(self, t: float, lam: float | None = None) -> Any:
        mem = self.settings.memory
        lam = lam or mem.decay_lambda
        probs = self.memorial(lam)
        n = self.store.count(self.settings.home)
        coverage = self.store.task(self.settings.home, n).coverage if n else np.zeros(self.semantic_spec.shape, bool)
        return messages.semantic_msg(messages.SemanticLayers(
            self.semantic_spec, probs, coverage, "memorial", self.settings.home, n, lam, mem.decay_mode, stamp=t))

    def _publish_memorial(self, t: float) -> None:
        self.pubs[TopicName.MAP_MEMORIAL].publish(self._memorial_msg(t))

    # ------------------------------------------------------------------ services

    def _begin(self, T_map_dock: np.ndarray, task_id: str) -> None:
        mem = self.settings.memory
        initial = self.memorial() if mem.mode == "thesis" and mem.decay_lambda < 1.0 else None
        self.core.begin_task(T_map_dock, initial)
        self.scans.clear()
        self.frames.clear()
        self.task_id = task_id

    def _on_begin(self, req: Any) -> Any:
        with self.lock:
            if self.core is None:
                raise RuntimeError("mapping has no laser mounts yet (is sim_bridge publishing tf_static?)")
            if req.home and req.home != self.settings.home:
                raise ValueError(f"this mapping serves home {self.settings.home!r}, not {req.home!r}")
            dock = pose_matrix(req.dock_pose)
            if not np.isfinite(dock).all() or len(req.task_id) > MAX_TEXT:
                raise ValueError("the dock pose must be finite and the task id short")
            self._begin(dock, req.task_id)
            n = self.store.count(self.settings.home)
        publish_state(self.bus, "mapping", f"task {req.task_id!r} started; {n} finished tasks in memory")
        return new(f"{registry.BEGIN_TASK}_Response", success=True, message=f"task {req.task_id!r} started",
                   finished_tasks=n)

    def _on_finish(self, req: Any) -> Any:
        if len(req.meta_json) > MAX_META:
            raise ValueError(f"meta_json of {len(req.meta_json)} characters is too long (at most {MAX_META})")
        meta = json.loads(req.meta_json) if req.meta_json else {}
        if not isinstance(meta, dict):
            raise ValueError("meta_json must be a JSON object")
        if "found" in meta:
            meta["found"] = found_record(meta["found"], self.receptacles, len(CLASS_NAMES))
        with self.lock:
            if self.core is None:
                raise RuntimeError("no task is running")
            probs, coverage = self.core.semantic.snapshot()
            meta.setdefault("task_id", self.task_id)
            seq = self.store.add_task(self.settings.home, probs, coverage, meta)
            for lam, evidence in list(self.places.items()):
                if evidence.n == seq - 1:  # a new task (a retried one is stored, and counted, once)
                    evidence.add_record(meta.get("found"))
                elif evidence.n != seq:
                    del self.places[lam]  # rebuilt from the store when next asked
            t = max(self.core.last_scan_t, 0.0)
            self._publish_memorial(t)
        return new(f"{registry.FINISH_TASK}_Response", success=True, message=f"stored as task {seq}", task_seq=seq)

    def _on_get_map(self, req: Any) -> Any:
        empty_occ = messages.occupancy_msg(0.0, self.occupancy_spec, np.full(self.occupancy_spec.shape, -1))
        empty_sem = messages.semantic_msg(messages.SemanticLayers(
            self.semantic_spec, np.zeros((*self.semantic_spec.shape, len(CLASS_NAMES))),
            np.zeros(self.semantic_spec.shape, dtype=bool), "empty"))
        with self.lock:
            if req.kind == "memorial":
                if not 0.0 < (req.decay_lambda or self.settings.memory.decay_lambda) <= 1.0:
                    raise ValueError(f"decay_lambda must be in (0, 1], got {req.decay_lambda}")
                return new(f"{registry.GET_MAP}_Response", success=True, message="memorial map",
                           occupancy=empty_occ, semantic=self._memorial_msg(0.0, req.decay_lambda or None))
            if req.kind not in ("occupancy", "semantic"):
                raise ValueError(f"unknown map kind {req.kind!r}; known: occupancy, semantic, memorial")
            if self.core is None:
                raise RuntimeError("no map yet: mapping is waiting for the laser mounts (tf_static)")
            t = max(self.core.last_scan_t, 0.0)
            occ = self._occupancy_msg(t) if req.kind == "occupancy" else empty_occ
            sem = self._semantic_msg(self._semantic_stamp()) if req.kind == "semantic" else empty_sem
        return new(f"{registry.GET_MAP}_Response", success=True, message=f"{req.kind} map at {t:.2f} s",
                   occupancy=occ, semantic=sem)

    def _on_get_places(self, req: Any) -> Any:
        lam = req.decay_lambda or PLACE_DECAY
        if not (math.isfinite(lam) and 0.0 < lam <= 1.0):
            raise ValueError(f"decay_lambda must be in (0, 1], got {req.decay_lambda}")
        with self.lock:
            evidence = self._place_evidence(lam)
        return messages.places_response(evidence, f"place evidence of {evidence.n} tasks (λ {lam:g})")

    def _place_evidence(self, lam: float) -> PlaceEvidence:
        """The home's place evidence for a decay: kept up to date once asked, folded from the store at first."""
        if lam in self.places:
            self.places.move_to_end(lam)
            return self.places[lam]
        evidence = evidence_of(self.receptacles, len(CLASS_NAMES), lam,
                               (self._stored_found(m) for m in self.store.metas(self.settings.home)))
        self.places[lam] = evidence
        while len(self.places) > PLACE_DECAYS:
            self.places.popitem(last=False)
        return evidence

    def _stored_found(self, meta: dict) -> dict[str, list[int]] | None:
        """Where a stored task looked and what it found (None: it kept no record, or one this home refuses)."""
        if "found" not in meta:
            return None
        try:
            return found_record(meta["found"], self.receptacles, len(CLASS_NAMES))
        except ValueError as exc:
            log.warning("task %s: its place record is not this home's (%s); taken as looking nowhere",
                        meta.get("task_id", "?"), exc)
            return None

    def _on_wait(self, req: Any) -> Any:
        t = to_seconds(req.stamp)
        if not math.isfinite(req.timeout):
            raise ValueError(f"timeout must be finite, got {req.timeout}")
        timeout = min(req.timeout, MAX_WAIT) if req.timeout > 0 else 30.0  # one call may not hold the service
        with self.integrated:
            ok = self.integrated.wait_for(lambda: self.core is not None and self.core.integrated(t), timeout)
            until = min(self.core.last_scan_t, self.core.last_frame_t) if self.core is not None else 0.0
            if ok:
                self._maybe_publish(TopicName.MAP_OCCUPANCY, force=True)
                self._maybe_publish(TopicName.MAP_SEMANTIC, force=True)
        message = "integrated" if ok else (f"not integrated up to {t:.3f} s within {timeout:.1f} s "
                                           f"(scans until {self.core.last_scan_t if self.core else -1:.3f}, "
                                           f"frames until {self.core.last_frame_t if self.core else -1:.3f})")
        return new(f"{registry.WAIT_INTEGRATED}_Response", success=ok, message=message,
                   integrated_until=time_msg(max(until, 0.0)))


def setup(settings: MappingSettings):
    """The node setup for `bus.node.run_node`."""

    def run(bus: Bus, stop: threading.Event) -> None:
        MappingNode(bus, settings)
        publish_state(bus, "ready", f"home {settings.home}, memory {settings.memory.mode} "
                      f"(λ {settings.memory.decay_lambda}, {settings.memory.decay_mode}) in {settings.memory.store}")

    return run
