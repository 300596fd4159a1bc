"""Detections as ROS 2 messages, and back."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from bus.rosmsg import header, point_msg, pose_msg, to_seconds, vector_msg
from schemas import registry
from schemas.types import new
from world.detection import Detection
from world.vocabulary import CLASS_NAMES


def detection_msg(d: Detection) -> Any:
    """iqa_msgs/Detection of a Detection (the oracle's instance hint stays out of the message)."""
    return new(registry.DETECTION, class_id=d.cls_id, class_name=CLASS_NAMES[d.cls_id], score=float(d.score),
               box=np.asarray(d.box, dtype=np.int32), position=point_msg(d.position), extent=vector_msg(d.extent),
               num_points=int(d.n_points))


def detections_msg(t: float, source: str, T_map_optical: np.ndarray, items: Iterable[Detection]) -> Any:
    """iqa_msgs/Detections of one camera frame."""
    return new(registry.DETECTIONS, header=header(t, "map"), source=source, camera_pose=pose_msg(T_map_optical),
               detections=[detection_msg(d) for d in items])


def detections_from_msg(msg: Any) -> list[Detection]:
    """Detections of an iqa_msgs/Detections; raises ValueError on a class id outside the vocabulary."""
    out = []
    for d in msg.detections:
        if not 0 < d.class_id < len(CLASS_NAMES):
            raise ValueError(f"detection class id {d.class_id} outside 1..{len(CLASS_NAMES) - 1}")
        p, e = d.position, d.extent
        out.append(Detection(int(d.class_id), float(d.score), tuple(int(b) for b in d.box), (p.x, p.y, p.z),
                             (e.x, e.y, e.z), int(d.num_points)))
    return out


def detections_stamp(msg: Any) -> float:
    """Sim time of a detections message."""
    return to_seconds(msg.header.stamp)
