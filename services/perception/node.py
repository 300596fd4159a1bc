"""The perception node: camera frames plus the robot's pose in, detections in the map frame out."""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

import numpy as np

from bus.admission import Refusals, StampGate, drop_stamped_after
from bus.node import publish_state
from bus.posetrack import PoseTracker
from bus.rosmsg import camera_matrix, image_array, to_seconds
from bus.session import Bus, ReceivedSample
from schemas.registry import TopicName
from services.perception.detector import make_detector
from services.perception.messages import detections_msg
from services.perception.settings import PerceptionSettings
from world.detection import CameraImages, Detector
from world.robot import BASE_LINK, CAMERA_OPTICAL_FRAME

log = logging.getLogger(__name__)

STALL_REPORT_S = 10.0  # a frame pending this long (wall time) is logged with what it waits for

IMAGE_TOPICS = {"color": TopicName.CAMERA_COLOR, "depth": TopicName.CAMERA_DEPTH,
                "labels": TopicName.CAMERA_LABELS}


class PerceptionNode:
    """Pairs each camera frame with the odometry pose of its stamp, detects, publishes."""

    def __init__(self, bus: Bus, settings: PerceptionSettings, detector: Detector | None = None) -> None:
        self.bus, self.settings = bus, settings
        self.detector = detector or make_detector(settings.core())
        self.lock = threading.Lock()
        self.gate = StampGate(settings.bus.max_stamp_lead_s)
        self.poses = PoseTracker(gate=self.gate)
        self.frames: dict[float, dict[str, Any]] = {}
        self.arrived: dict[float, float] = {}  # each pending frame's first part's arrival (monotonic s)
        self.reported: set[float] = set()
        self.camera_k: np.ndarray | None = None
        self.published = 0
        self.refused = Refusals(log)
        self.pub = bus.publisher(TopicName.DETECTIONS)
        bus.subscribe(TopicName.TF_STATIC, lambda s: self.poses.on_tf(s.msg, static=True))
        bus.subscribe(TopicName.TF, self._on_tf)
        bus.subscribe(TopicName.ODOM, self._on_odom)
        bus.subscribe(TopicName.CAMERA_INFO, self._on_info)
        bus.subscribe(TopicName.CLOCK, self._on_clock)
        for part in sorted(self.detector.images):
            bus.subscribe(IMAGE_TOPICS[part], lambda s, part=part: self._on_image(s, part))

    def _on_tf(self, sample: ReceivedSample) -> None:
        self.poses.on_tf(sample.msg)
        with self.lock:
            self._drain()

    def _on_info(self, sample: ReceivedSample) -> None:
        k = camera_matrix(sample.msg)
        if k is None:
            self.refused.add("camera_info: intrinsics not finite or positive")
            return
        with self.lock:
            first, self.camera_k = self.camera_k is None, k
            if first:  # the frames that came before it
                self._drain()

    def _on_clock(self, sample: ReceivedSample) -> None:
        t = to_seconds(sample.msg.clock)
        if self.gate.on_clock(t):  # a reset: frames stamped after the new time are the old run's
            with self.lock:
                drop_stamped_after(self.frames, t)
                drop_stamped_after(self.arrived, t)

    def _on_odom(self, sample: ReceivedSample) -> None:
        self.poses.on_odom(sample.msg)
        with self.lock:
            self._drain()

    def _on_image(self, sample: ReceivedSample, part: str) -> None:
        t = to_seconds(sample.msg.header.stamp)
        if (why := self.gate.refusal(t)) is not None:  # a frame from the future would hold up every later one
            self.refused.add(f"{part} image: {why}")
            return
        with self.lock:
            self.frames.setdefault(t, {})[part] = sample.msg
            self.arrived.setdefault(t, time.monotonic())
            while len(self.frames) > self.settings.pending_frames:
                old = min(self.frames)
                log.warning("camera frame %.3f dropped: %s", old, self._wait_reason(old))
                self._forget(old)
            self._drain()

    def _forget(self, t: float) -> None:
        del self.frames[t]
        self.arrived.pop(t, None)
        self.reported.discard(t)

    def _wait_reason(self, t: float) -> str:
        """What the frame stamped t still waits for (call with the lock held)."""
        if self.camera_k is None:
            return "no camera_info yet"
        missing = sorted(set(self.detector.images) - set(self.frames[t]))
        if missing:
            return f"its {', '.join(missing)} image never came"
        if self.poses.pose_at(t) is None:
            return (f"no pose at its stamp (odometry until {self.poses.newest_odom():.3f}, "
                    f"map->odom until {self.poses.tf.newest_stamp('odom') or -1:.3f})")
        if self.poses.tf.lookup(BASE_LINK, CAMERA_OPTICAL_FRAME, at=t) is None:
            return "no arm transforms at its stamp"
        return "an older frame"

    def report_stalled(self, after: float) -> None:
        """Log, once per frame, each frame pending for more than `after` s and what it waits for."""
        now = time.monotonic()
        with self.lock:
            self.reported &= set(self.frames)  # a reset dropped some without _forget
            for t in sorted(self.frames):
                if t not in self.reported and now - self.arrived.get(t, now) > after:
                    self.reported.add(t)
                    log.warning("camera frame %.3f waits for %.0f s: %s", t, now - self.arrived[t],
                                self._wait_reason(t))

    def _drain(self) -> None:
        if self.camera_k is None:
            return
        for t in sorted(self.frames):  # in stamp order
            parts = self.frames[t]
            if len(parts) < len(self.detector.images):
                continue
            T_map_base = self.poses.pose_at(t)
            T_base_cam = self.poses.tf.lookup(BASE_LINK, CAMERA_OPTICAL_FRAME, at=t)  # the arm at t
            if T_map_base is None or T_base_cam is None:
                return  # frames wait in stamp order
            self._forget(t)
            self._detect(t, parts, T_map_base @ T_base_cam)

    def _detect(self, t: float, parts: dict[str, Any], T_map_optical: np.ndarray) -> None:
        try:
            arrays = {part: image_array(msg) for part, msg in parts.items()}
            images = CameraImages(arrays.get("color"), arrays["depth"], arrays.get("labels"))
            dets = self.detector.detect(images, self.camera_k, T_map_optical)
        except ValueError as exc:
            log.warning("frame %.3f skipped: %s", t, exc)
            return
        self.pub.publish(detections_msg(t, self.detector.name, T_map_optical, dets))
        self.published += 1


def setup(settings: PerceptionSettings):
    """The node setup for `bus.node.run_node`."""

    def run(bus: Bus, stop: threading.Event) -> None:
        node = PerceptionNode(bus, settings)

        def watch() -> None:
            while not stop.wait(STALL_REPORT_S):
                node.report_stalled(STALL_REPORT_S)

        threading.Thread(target=watch, name="perception-stalls", daemon=True).start()
        publish_state(bus, "ready", f"detector {node.detector.name}")

    return run
