"""Conversions between numpy and common ROS 2 message types (stamps, poses, transforms, images)."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from schemas import registry
from schemas.types import new

IMAGE_ENCODINGS = {"rgb8": (np.uint8, 3), "32FC1": (np.float32, 1), "16UC1": (np.uint16, 1), "mono8": (np.uint8, 1)}


def time_msg(t: float) -> Any:
    """builtin_interfaces/Time of a time in seconds."""
    ns = int(round(t * 1e9))
    return new("builtin_interfaces/msg/Time", sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def to_seconds(stamp: Any) -> float:
    """Seconds of a builtin_interfaces/Time."""
    return stamp.sec + stamp.nanosec * 1e-9


def header(t: float, frame_id: str) -> Any:
    """std_msgs/Header at sim time t."""
    return new("std_msgs/msg/Header", stamp=time_msg(t), frame_id=frame_id)


def point_msg(v: Iterable[float]) -> Any:
    """geometry_msgs/Point of three numbers."""
    x, y, z = (float(a) for a in v)
    return new("geometry_msgs/msg/Point", x=x, y=y, z=z)


def vector_msg(v: Iterable[float]) -> Any:
    """geometry_msgs/Vector3 of three numbers."""
    x, y, z = (float(a) for a in v)
    return new("geometry_msgs/msg/Vector3", x=x, y=y, z=z)


def quaternion(R: np.ndarray) -> Any:
    """geometry_msgs/Quaternion of a rotation matrix."""
    x, y, z, w = Rotation.from_matrix(np.asarray(R)[:3, :3]).as_quat()
    return new("geometry_msgs/msg/Quaternion", x=float(x), y=float(y), z=float(z), w=float(w))


def rotation(q: Any) -> np.ndarray:
    """Rotation matrix of a geometry_msgs/Quaternion."""
    return Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()


def pose_msg(T: np.ndarray) -> Any:
    """geometry_msgs/Pose of a 4x4 transform."""
    p = new("geometry_msgs/msg/Point", x=float(T[0, 3]), y=float(T[1, 3]), z=float(T[2, 3]))
    return new("geometry_msgs/msg/Pose", position=p, orientation=quaternion(T))


def pose_matrix(pose: Any) -> np.ndarray:
    """4x4 transform of a geometry_msgs/Pose."""
    T = np.eye(4)
    T[:3, :3] = rotation(pose.orientation)
    T[:3, 3] = (pose.position.x, pose.position.y, pose.position.z)
    return T


def transform_stamped(t: float, parent: str, child: str, T: np.ndarray) -> Any:
    """geometry_msgs/TransformStamped of parent->child."""
    v = new("geometry_msgs/msg/Vector3", x=float(T[0, 3]), y=float(T[1, 3]), z=float(T[2, 3]))
    tf = new("geometry_msgs/msg/Transform", translation=v, rotation=quaternion(T))
    return new(registry.TRANSFORM_STAMPED, header=header(t, parent), child_frame_id=child, transform=tf)


def tf_message(t: float, transforms: list[tuple[str, str, np.ndarray]]) -> Any:
    """tf2_msgs/TFMessage of (parent, child, T) triples."""
    return new(registry.TF_MESSAGE, transforms=[transform_stamped(t, p, c, T) for p, c, T in transforms])


def transform_matrix(ts: Any) -> np.ndarray:
    """4x4 transform of a geometry_msgs/TransformStamped."""
    T = np.eye(4)
    T[:3, :3] = rotation(ts.transform.rotation)
    tr = ts.transform.translation
    T[:3, 3] = (tr.x, tr.y, tr.z)
    return T


def camera_matrix(info: Any) -> np.ndarray | None:
    """The 3x3 intrinsics of a sensor_msgs/CameraInfo, or None if they are not finite with positive focal lengths."""
    k = np.asarray(info.k, dtype=float)
    if k.shape != (9,) or not np.isfinite(k).all() or k[0] <= 0 or k[4] <= 0:
        return None
    return k.reshape(3, 3)


def yaw_of(R: np.ndarray) -> float:
    """Rotation about z of a (mostly planar) rotation matrix."""
    return float(np.arctan2(R[1, 0], R[0, 0]))


def image_msg(t: float, frame_id: str, array: np.ndarray, encoding: str) -> Any:
    """sensor_msgs/Image of a numpy image (rgb8, 32FC1, 16UC1, mono8)."""
    dtype, channels = IMAGE_ENCODINGS[encoding]
    a = np.ascontiguousarray(array, dtype=dtype)
    h, w = a.shape[:2]
    data = a.view(np.uint8).reshape(-1)
    return new(registry.IMAGE, header=header(t, frame_id), height=h, width=w, encoding=encoding,
               is_bigendian=0, step=w * channels * a.itemsize, data=data)


def image_array(msg: Any) -> np.ndarray:
    """Numpy image of a sensor_msgs/Image; raises ValueError on an unknown encoding or a bad size."""
    if msg.encoding not in IMAGE_ENCODINGS:
        raise ValueError(f"unsupported image encoding {msg.encoding!r}; known: {sorted(IMAGE_ENCODINGS)}")
    dtype, channels = IMAGE_ENCODINGS[msg.encoding]
    expected = msg.height * msg.width * channels * np.dtype(dtype).itemsize
    if len(msg.data) != expected:
        raise ValueError(f"image data has {len(msg.data)} bytes, expected {expected}")
    shape = (msg.height, msg.width, channels) if channels > 1 else (msg.height, msg.width)
    return np.asarray(msg.data, dtype=np.uint8).view(dtype).reshape(shape)
