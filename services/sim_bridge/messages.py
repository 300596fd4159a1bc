"""The sim core's state as ROS 2 messages."""

from __future__ import annotations

from typing import Any

import numpy as np

from bus.rosmsg import header, image_msg, pose_msg, time_msg
from schemas import registry
from schemas.registry import TopicName
from schemas.types import new
from world.arrangement import Arrangement, object_label
from world.robot import CAMERA_OPTICAL_FRAME
from world.sensors import CameraFrame, CameraSpec, LaserSpec, intrinsics


def laser_scan(t: float, frame_id: str, ranges: np.ndarray, spec: LaserSpec) -> Any:
    """sensor_msgs/LaserScan of one simulated scan (all rays at the same instant)."""
    return new(
        registry.LASER_SCAN, header=header(t, frame_id), angle_min=spec.angle_min, angle_max=spec.angle_max,
        angle_increment=spec.angle_increment, time_increment=0.0, scan_time=1.0 / spec.rate_hz,
        range_min=spec.range_min, range_max=spec.range_max,
        ranges=np.asarray(ranges, dtype=np.float32), intensities=np.zeros(0, dtype=np.float32),
    )


def camera_images(t: float, frame: CameraFrame) -> dict[str, Any]:
    """Color, depth and label images of one camera frame, by topic."""
    f = CAMERA_OPTICAL_FRAME
    return {
        TopicName.CAMERA_COLOR: image_msg(t, f, frame.color, "rgb8"),
        TopicName.CAMERA_DEPTH: image_msg(t, f, frame.depth, "32FC1"),
        TopicName.CAMERA_LABELS: image_msg(t, f, frame.labels, "16UC1"),
    }


def camera_info(t: float, spec: CameraSpec) -> Any:
    """sensor_msgs/CameraInfo of the pinhole camera (no distortion)."""
    K = intrinsics(spec)
    P = np.hstack([K, np.zeros((3, 1))])
    roi = new("sensor_msgs/msg/RegionOfInterest", x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    return new(
        registry.CAMERA_INFO, header=header(t, CAMERA_OPTICAL_FRAME), height=spec.height, width=spec.width,
        distortion_model="plumb_bob", d=np.zeros(5), k=K.reshape(-1).astype(float), r=np.eye(3).reshape(-1),
        p=P.reshape(-1).astype(float), binning_x=0, binning_y=0, roi=roi,
    )


def joint_state(t: float, names: list[str], positions: np.ndarray, velocities: np.ndarray) -> Any:
    """sensor_msgs/JointState."""
    return new(registry.JOINT_STATE, header=header(t, ""), name=list(names),
               position=np.asarray(positions, dtype=float), velocity=np.asarray(velocities, dtype=float),
               effort=np.zeros(0))


def clock(t: float) -> Any:
    """rosgraph_msgs/Clock."""
    return new(registry.CLOCK, clock=time_msg(t))


def sim_truth(t: float, scene_name: str, arrangement: Arrangement | None, T_world_base: np.ndarray,
              door_angles: dict[str, float]) -> Any:
    """iqa_msgs/SimTruth: robot pose, objects and door angles (evaluation only)."""
    objects = []
    for obj in arrangement.objects if arrangement is not None else ():
        objects.append(new(
            registry.OBJECT_INSTANCE, name=obj.name, cls=obj.cls, label=object_label(obj), receptacle=obj.receptacle,
            position=new("geometry_msgs/msg/Point", x=obj.x, y=obj.y, z=obj.z), yaw=obj.yaw,
        ))
    names = sorted(door_angles)
    return new(
        registry.SIM_TRUTH, header=header(t, "map"), scene_name=scene_name,
        arrangement_seed=arrangement.seed if arrangement is not None else -1,
        robot_pose=pose_msg(T_world_base), objects=objects, door_names=names,
        door_angles=np.array([door_angles[n] for n in names], dtype=float),
    )
