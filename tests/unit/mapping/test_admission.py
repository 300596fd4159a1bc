"""What mapping refuses from the bus: hostile but well-formed scans and detections, stamps, unpaired floods."""

from __future__ import annotations

import numpy as np
import pytest

from bus.admission import StampGate
from services.mapping.admission import (
    MAX_RANGES,
    ScanPairs,
    detections_refusal,
    finite_depth,
    scan_refusal,
)
from services.perception.messages import detections_msg
from services.sim_bridge.messages import laser_scan
from world.detection import Detection
from world.robot import LASER_FRONT_LINK, LASER_REAR_LINK
from world.sensors import LaserSpec

LASERS = (LASER_FRONT_LINK, LASER_REAR_LINK)


def scan(frame: str = LASER_FRONT_LINK, n: int = 1440):
    return laser_scan(1.0, frame, np.full(n, 2.0, dtype=np.float32), LaserSpec())


def detections(score: float = 0.9, cls_id: int = 3, zero_rotation: bool = False):
    """Well-formed detections, then made hostile field by field (as a client could send them)."""
    d = Detection(cls_id=3, score=0.9, box=(0, 0, 4, 4), position=(1.0, 2.0, 0.5), extent=(0.1, 0.1, 0.1),
                  n_points=50)
    msg = detections_msg(1.0, "test", np.eye(4), [d])
    msg.detections[0].score, msg.detections[0].class_id = score, cls_id
    if zero_rotation:
        q = msg.camera_pose.orientation
        q.x = q.y = q.z = q.w = 0.0
    return msg


def test_the_stamp_gate_refuses_non_finite_negative_and_far_future_stamps_and_follows_resets() -> None:
    gate = StampGate(max_lead=5.0)
    assert gate.refusal(1e9) is None  # no clock yet: nothing to compare with
    gate.on_clock(10.0)
    assert gate.refusal(14.9) is None
    assert gate.refusal(2147483647.3) == "stamp ahead of /clock"
    assert gate.refusal(float("nan")) and gate.refusal(-1.0) and gate.refusal(float("inf"))
    gate.on_clock(float("nan"))  # a hostile clock is ignored
    gate.on_clock(0.5)  # a reset: time starts again
    assert gate.refusal(0.6) is None and gate.refusal(10.0) == "stamp ahead of /clock"


def test_scans_from_unknown_lasers_with_bad_geometry_or_size_are_refused() -> None:
    assert scan_refusal(scan(), LASERS) is None
    assert scan_refusal(scan("laser_elsewhere"), LASERS) == "unknown laser frame"
    bad = scan()
    bad.angle_increment = float("nan")
    assert scan_refusal(bad, LASERS) == "scan geometry not finite"
    assert scan_refusal(scan(n=MAX_RANGES + 1), LASERS) == "scan size"
    assert scan_refusal(scan(n=0), LASERS) == "scan size"


@pytest.mark.parametrize(("kwargs", "reason"), [
    ({"score": float("nan")}, "detection not finite"),
    ({"score": 1e308}, "score outside"),
    ({"cls_id": 10_000}, "unknown class"),
    ({"zero_rotation": True}, "camera pose"),
])
def test_hostile_detections_are_refused(kwargs, reason) -> None:
    assert detections_refusal(detections(), 40) is None
    assert reason in detections_refusal(detections(**kwargs), 40)


def test_unpaired_scans_wait_in_a_bounded_buffer_and_come_out_alone_in_stamp_order() -> None:
    pairs = ScanPairs(LASERS, pending=5)
    out = []
    for k in range(100):  # a flood from one laser: never a pair
        out += pairs.add(float(k), LASER_FRONT_LINK, "front")
        assert len(pairs) <= 5
    assert [t for t, _ in out] == [float(k) for k in range(95)]
    ready = pairs.add(99.0, LASER_REAR_LINK, "rear")  # completes 99: the older ones come first, alone
    assert [t for t, _ in ready] == [95.0, 96.0, 97.0, 98.0, 99.0]
    assert ready[-1][1] == {LASER_FRONT_LINK: "front", LASER_REAR_LINK: "rear"} and len(pairs) == 0


def test_a_pair_comes_out_in_the_lasers_order_whichever_scan_arrived_first() -> None:
    # the merged cloud's point order steers kiss-icp, so the bus's arrival order must not reach it
    for first, second in (LASERS, LASERS[::-1]):
        pairs = ScanPairs(LASERS, pending=5)
        assert pairs.add(1.0, first, first) == []
        ((_, parts),) = pairs.add(1.0, second, second)
        assert list(parts) == list(LASERS)


def test_depth_keeps_only_finite_positive_pixels() -> None:
    depth = np.array([[1.0, np.nan], [np.inf, -2.0]], dtype=np.float32)
    assert finite_depth(depth).tolist() == [[1.0, 0.0], [0.0, 0.0]]
