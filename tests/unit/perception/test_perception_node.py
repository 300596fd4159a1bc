"""The perception node refuses what would hold it up or poison it: future frames, bad intrinsics."""

from __future__ import annotations

import numpy as np

from bus.rosmsg import image_msg
from bus.session import Bus, ReceivedSample
from services.perception.detector import OracleDetector
from services.perception.node import PerceptionNode
from services.perception.settings import PerceptionSettings
from services.sim_bridge.messages import camera_info
from world.robot import CAMERA_OPTICAL_FRAME
from world.sensors import CameraSpec


def sample(msg) -> ReceivedSample:
    return ReceivedSample(msg, "test", None)


def test_a_frame_from_the_future_and_bad_intrinsics_are_refused_and_counted(bus_settings) -> None:
    with Bus(bus_settings, "perception_test") as bus:
        node = PerceptionNode(bus, PerceptionSettings(bus=bus_settings, detector="oracle"), OracleDetector())
        node.gate.on_clock(10.0)
        depth = np.ones((4, 4), dtype=np.float32)
        node._on_image(sample(image_msg(1e6, CAMERA_OPTICAL_FRAME, depth, "32FC1")), "depth")
        node._on_image(sample(image_msg(10.2, CAMERA_OPTICAL_FRAME, depth, "32FC1")), "depth")
        assert list(node.frames) == [10.2]
        info = camera_info(10.0, CameraSpec())
        info.k[0] = float("nan")
        node._on_info(sample(info))
        assert node.camera_k is None
        assert sum(node.refused.values()) == 2
        node._on_info(sample(camera_info(10.0, CameraSpec())))
        assert node.camera_k is not None and node.camera_k[0, 0] > 0


def test_a_frame_that_waits_too_long_is_logged_once_with_what_it_waits_for(bus_settings, caplog) -> None:
    with Bus(bus_settings, "perception_test") as bus:
        node = PerceptionNode(bus, PerceptionSettings(bus=bus_settings, detector="oracle"), OracleDetector())
        node.gate.on_clock(1.0)
        depth = np.ones((4, 4), dtype=np.float32)
        node._on_image(sample(image_msg(0.8, CAMERA_OPTICAL_FRAME, depth, "32FC1")), "depth")
        node.report_stalled(after=0.0)
        assert "camera frame 0.800 waits" in caplog.text and "no camera_info yet" in caplog.text
        node._on_info(sample(camera_info(0.8, CameraSpec())))  # its labels never come
        caplog.clear()
        node.report_stalled(after=0.0)
        assert caplog.text == ""  # once per frame
        node._on_image(sample(image_msg(1.0, CAMERA_OPTICAL_FRAME, depth, "32FC1")), "depth")
        node.report_stalled(after=0.0)
        assert "camera frame 1.000 waits" in caplog.text and "labels image never came" in caplog.text
