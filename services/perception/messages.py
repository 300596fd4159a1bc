"""Detections and object tracks as ROS 2 messages, and back."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from iqa.rosmsg import header, pose_msg, to_seconds
from iqa.vocabulary import CLASS_NAMES
from schemas import registry
from schemas.types import new
from services.perception.detection import Detection


def _point(v: Iterable[float]) -> Any:
    x, y, z = (float(a) for a in v)
    return new("geometry_msgs/msg/Point", x=x, y=y, z=z)


def _vector(v: Iterable[float]) -> Any:
    x, y, z = (float(a) for a in v)
    return new("geometry_msgs/msg/Vector3", x=x, y=y, z=z)


def detection_msg(d: Detection) -> Any:
    """iqa_msgs/Detection of a Detection (the oracle's instance hint stays out of the message)."""
    return new(registry.DETECTION, class_id=d.cls_id, class_name=CLASS_NAMES[d.cls_id], score=float(d.score),
               box=np.asarray(d.box, dtype=np.int32), position=_point(d.position), extent=_vector(d.extent),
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


def track_msgs(tracks: Iterable[Any]) -> list[Any]:
    """iqa_msgs/ObjectTrack messages of semantic-map tracks."""
    return [new(registry.OBJECT_TRACK, class_id=int(t.cls_id), position=_point(t.position), extent=_vector(t.extent),
                observations=int(t.observations), inner_points=int(t.inner_points), score=float(t.score),
                in_view=int(t.in_view))
            for t in tracks]


def tracks_from_msgs(msgs: Iterable[Any]) -> list[Any]:
    """Semantic-map tracks of iqa_msgs/ObjectTrack messages (for evidence queries on a client)."""
    from services.mapping.semantic import ObjectTrack

    return [ObjectTrack(int(m.class_id), np.array([m.position.x, m.position.y, m.position.z]),
                        np.array([m.extent.x, m.extent.y, m.extent.z]), observations=int(m.observations),
                        score=float(m.score), inner_points=int(m.inner_points), in_view=int(m.in_view))
            for m in msgs]
