"""`iqa record`: a rerun recording of the robot model, scans, camera, poses and scene as they arrive."""

from __future__ import annotations

import logging
import tempfile
import threading
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import yaml

from bus.rosmsg import image_array, pose_matrix, to_seconds
from bus.session import Bus, ReceivedSample
from bus.tfbuffer import TfBuffer
from schemas import registry
from schemas.registry import TopicName
from world.robot import BASE_LINK
from world.vocabulary import CLASS_NAMES, LABEL_STRIDE

log = logging.getLogger(__name__)



def boxes_of(solids: list[Any]) -> rr.Boxes3D:
    """Rerun boxes of box solids (others drawn as their bounding boxes)."""
    from scipy.spatial.transform import Rotation

    centers = [s.pose[:3, 3] for s in solids]
    half = [np.array(s.size if s.kind == "box" else (s.size[0], s.size[1], s.size[2] if s.kind == "sphere"
                     else s.size[2] / 2)) / (2 if s.kind == "box" else 1) for s in solids]
    quats = [Rotation.from_matrix(s.pose[:3, :3]).as_quat() for s in solids]
    colors = [np.asarray(s.color) * 255 for s in solids]
    return rr.Boxes3D(centers=centers, half_sizes=half, quaternions=quats, colors=np.array(colors, dtype=np.uint8),
                      labels=[s.name for s in solids], fill_mode="solid")


class Recorder:
    """Subscribes to the robot's streams and logs them to a rerun file on the sim-time timeline."""

    def __init__(self, bus: Bus, path: Path) -> None:
        self.bus = bus
        self.rec = rr.RecordingStream("memorial-iqa", recording_id=f"record-{path.stem}")
        self.rec.save(str(path))
        self.lock = threading.Lock()
        self.tf = TfBuffer()
        self.base_pose: np.ndarray | None = None
        self.scene: Any = None
        self.counts: dict[str, int] = {}
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.rec.log("world/camera/image/labels", rr.AnnotationContext(
            [(i, name) for i, name in enumerate(CLASS_NAMES)]), static=True)
        handlers = {
            TopicName.ROBOT_DESCRIPTION: self._on_urdf, TopicName.SIM_SCENE: self._on_scene,
            TopicName.SIM_TRUTH: self._on_truth,
            TopicName.TF_STATIC: self._on_tf, TopicName.TF: self._on_tf, TopicName.CAMERA_COLOR: self._on_color,
            TopicName.CAMERA_DEPTH: self._on_depth, TopicName.CAMERA_LABELS: self._on_labels,
            TopicName.CAMERA_INFO: self._on_info, **dict.fromkeys(registry.LASER_TOPICS, self._on_scan),
        }
        for topic, handler in handlers.items():
            if bus.may_read(topic):  # a viewer records what the robot senses, not the simulation's truth
                bus.subscribe(topic, self._counted(topic, handler))

    def _counted(self, topic: str, handler: Any) -> Any:
        def run(sample: ReceivedSample) -> None:
            with self.lock:
                self.counts[topic] = self.counts.get(topic, 0) + 1
                stamp = getattr(getattr(sample.msg, "header", None), "stamp", None)
                if stamp is not None:
                    self.rec.set_time("sim_time", duration=to_seconds(stamp))
                handler(sample.msg)
        return run

    # ------------------------------------------------------------------ static things

    def _on_urdf(self, msg: Any) -> None:
        with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as f:
            f.write(msg.data)
        self.rec.log_file_from_path(f.name, entity_path_prefix="world/robot_model", static=True)

    def _on_scene(self, msg: Any) -> None:
        from world.scene import scene_from_dict, scene_solids

        self.scene = scene_from_dict(yaml.safe_load(msg.data), TopicName.SIM_SCENE)
        solids = [s for s in scene_solids(self.scene) if "/door" not in s.name and "/handle" not in s.name
                  and s.name != "floor"]
        self.rec.log("world/scene", boxes_of(solids), static=True)

    # ------------------------------------------------------------------ moving things

    def _on_truth(self, msg: Any) -> None:
        self.base_pose = pose_matrix(msg.robot_pose)
        T = self.base_pose
        self.rec.log("world/robot", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
        self.rec.log("tf", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3], parent_frame="map",
                                           child_frame="odom_truth"))
        if msg.objects:
            pts = [(o.position.x, o.position.y, o.position.z) for o in msg.objects]
            self.rec.log("world/objects", rr.Points3D(pts, labels=[o.name for o in msg.objects], radii=0.03))
        if self.scene is not None and len(msg.door_names):
            from world.scene import container_solids

            angles = dict(zip(msg.door_names, msg.door_angles, strict=True))
            doors = [s for c in self.scene.containers for s in container_solids(c, float(angles.get(c.name, 0.0)))
                     if s.name.endswith(("/door", "/handle"))]
            self.rec.log("world/doors", boxes_of(doors))
            for name, angle in angles.items():
                self.rec.log(f"plots/door_angle/{name}", rr.Scalars(float(angle)))

    def _on_tf(self, msg: Any) -> None:
        self.tf.add_message(msg)
        for ts in msg.transforms:
            tr, q = ts.transform.translation, ts.transform.rotation
            self.rec.log("tf", rr.Transform3D(translation=[tr.x, tr.y, tr.z], quaternion=[q.x, q.y, q.z, q.w],
                                               parent_frame=ts.header.frame_id, child_frame=ts.child_frame_id))

    def _world_pose(self, frame: str) -> np.ndarray | None:
        T_base = self.tf.lookup(BASE_LINK, frame)
        if T_base is None or self.base_pose is None:
            return None
        return self.base_pose @ T_base

    def _on_scan(self, msg: Any) -> None:
        T = self._world_pose(msg.header.frame_id)
        if T is None:
            return
        ranges = np.asarray(msg.ranges, dtype=float)
        angles = msg.angle_min + msg.angle_increment * np.arange(len(ranges))
        ok = np.isfinite(ranges)
        pts = np.stack([ranges[ok] * np.cos(angles[ok]), ranges[ok] * np.sin(angles[ok]), np.zeros(ok.sum())], 1)
        world = pts @ T[:3, :3].T + T[:3, 3]
        self.rec.log(f"world/{msg.header.frame_id}/points", rr.Points3D(world, radii=0.01))

    def _camera_entity(self, msg: Any) -> str:
        T = self._world_pose(msg.header.frame_id)
        if T is not None:
            self.rec.log("world/camera", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
        return "world/camera/image"

    def _on_info(self, msg: Any) -> None:
        K = np.asarray(msg.k).reshape(3, 3)
        self.rec.log("world/camera/image", rr.Pinhole(image_from_camera=K, width=msg.width, height=msg.height,
                                                      camera_xyz=rr.ViewCoordinates.RDF))

    def _on_color(self, msg: Any) -> None:
        self.rec.log(f"{self._camera_entity(msg)}/color", rr.Image(image_array(msg)))

    def _on_depth(self, msg: Any) -> None:
        self.rec.log("world/camera/image/depth", rr.DepthImage(image_array(msg), meter=1.0))

    def _on_labels(self, msg: Any) -> None:
        classes = (image_array(msg) // LABEL_STRIDE).astype(np.uint16)
        self.rec.log("world/camera/image/labels", rr.SegmentationImage(classes))

    def close(self) -> dict[str, int]:
        """Flush and close the file; returns how many messages of each topic were recorded."""
        with self.lock:
            self.rec.flush()
            self.rec.disconnect()
            return dict(self.counts)


def record(bus: Bus, path: Path, duration: float, stop: threading.Event | None = None) -> dict[str, int]:
    """Record for `duration` seconds of wall time (or until `stop` is set)."""
    stop = stop or threading.Event()
    recorder = Recorder(bus, path)
    stop.wait(duration)
    return recorder.close()
