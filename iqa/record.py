"""`iqa record`: a rerun recording of what the robot senses and thinks as it arrives: the robot model, scans,
camera, true and estimated poses, the maps, detections, object tracks and the planner's state, on a blueprint."""

from __future__ import annotations

import logging
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import yaml

from bus.rosmsg import image_array, pose_matrix, to_seconds
from bus.session import Bus, ReceivedSample
from bus.tfbuffer import TfBuffer
from iqa import mindviews
from schemas import registry
from schemas.registry import TopicName
from world.robot import BASE_LINK
from world.vocabulary import CLASS_NAMES, LABEL_STRIDE

log = logging.getLogger(__name__)

JPEG_QUALITY = 80
SCAN_PERIOD_S = 0.5  # s of sim time between two scans drawn of one laser
SCAN_RAY_STEP = 2  # every n-th ray of a scan drawn
TF_PERIOD_S = 0.1  # s of sim time between two transforms logged of one frame (the arm's come at 50 Hz)
MAP_PERIOD_S = 1.0  # s of sim time between two live maps drawn of one kind (occupancy, semantic)
MAP_TOPICS = (TopicName.MAP_OCCUPANCY, TopicName.MAP_SEMANTIC, TopicName.MAP_MEMORIAL)


def blueprint() -> Any:
    """The layout a recording opens on: the 3D scene with the maps, the camera with its boxes, the planner's log,
    the localisation error and door angles."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(rrb.Horizontal(
        rrb.Spatial3DView(origin="world", name="robot, maps and tracks"),
        rrb.Vertical(
            rrb.Spatial2DView(origin="world/camera/image", name="camera and detections"),
            rrb.TextLogView(origin="planner", name="planner"),
            rrb.TimeSeriesView(origin="plots", name="localisation error, doors"),
        ),
        column_shares=[3, 2],
    ), collapse_panels=True)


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
    """Subscribes to the robot's streams and logs them to a rerun file: on the sim-time timeline (each sample at its
    stamp), the task timeline (one per question) and the session's wall time."""

    def __init__(self, bus: Bus, path: Path, labels: bool = False) -> None:
        self.bus = bus
        self.rec = rr.RecordingStream("memorial-iqa", recording_id=f"record-{path.stem}")
        self.rec.save(str(path))
        self.lock = threading.Lock()
        self.tf = TfBuffer()
        self.base_pose: np.ndarray | None = None
        self.scene: Any = None
        self.counts: dict[str, int] = {}
        self.started = time.monotonic()
        self.task = 0  # the session's task count: a new one each time the planner takes a question
        self.asked: int | None = None  # class id the current question asks about
        self.estimate: np.ndarray | None = None  # T_map_base as the robot's odometry and map fix have it
        self.last_scan: dict[str, float] = {}  # per laser, the stamp of the last scan drawn
        self.last_tf: dict[str, float] = {}  # per child frame, the stamp of the last transform logged
        self.last_map: dict[str, float] = {}  # per map kind, the stamp of the last one drawn
        self.last_objects: tuple = ()
        self.last_angles: dict[str, float] = {}
        self.rec.send_blueprint(blueprint())
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        if labels:
            self.rec.log("world/camera/image/labels", rr.AnnotationContext(
                [(i, name) for i, name in enumerate(CLASS_NAMES)]), static=True)
        handlers = {
            TopicName.ROBOT_DESCRIPTION: self._on_urdf, TopicName.SIM_SCENE: self._on_scene,
            TopicName.SIM_TRUTH: self._on_truth,
            TopicName.TF_STATIC: self._on_tf, TopicName.TF: self._on_tf, TopicName.CAMERA_COLOR: self._on_color,
            TopicName.CAMERA_DEPTH: self._on_depth, **({TopicName.CAMERA_LABELS: self._on_labels} if labels else {}),
            TopicName.CAMERA_INFO: self._on_info, **dict.fromkeys(registry.LASER_TOPICS, self._on_scan),
            TopicName.ODOM: self._on_odom, TopicName.DETECTIONS: self._on_detections, TopicName.STATUS: self._on_status,
            **dict.fromkeys(MAP_TOPICS, self._on_map),
        }
        for topic, handler in handlers.items():
            if bus.may_read(topic):  # a viewer records what the robot senses, not the simulation's truth
                bus.subscribe(topic, self._counted(topic, handler))

    def _counted(self, topic: str, handler: Any) -> Any:
        def run(sample: ReceivedSample) -> None:
            with self.lock:
                self.counts[topic] = self.counts.get(topic, 0) + 1
                self.rec.set_time("session_time", duration=time.monotonic() - self.started)
                self.rec.set_time("task", sequence=self.task)
                stamp = getattr(getattr(sample.msg, "header", None), "stamp", None)
                if stamp is not None:
                    self.rec.set_time("sim_time", duration=to_seconds(stamp))
                try:
                    handler(sample.msg)
                except (ValueError, KeyError, IndexError) as exc:  # a message the views cannot draw: skipped
                    log.warning("%s not recorded: %s", topic, exc)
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
        objects = tuple((o.name, round(o.position.x, 3), round(o.position.y, 3), round(o.position.z, 3))
                        for o in msg.objects)
        if objects and objects != self.last_objects:  # logged when they move, not at every truth message
            self.last_objects = objects
            self.rec.log("world/objects", rr.Points3D([o[1:] for o in objects], labels=[o[0] for o in objects],
                                                      radii=0.03))
        angles = {n: round(float(a), 3) for n, a in zip(msg.door_names, msg.door_angles, strict=True)}
        if self.scene is not None and angles and angles != self.last_angles:
            from world.scene import container_solids

            self.last_angles = angles
            doors = [s for c in self.scene.containers for s in container_solids(c, float(angles.get(c.name, 0.0)))
                     if s.name.endswith(("/door", "/handle"))]
            self.rec.log("world/doors", boxes_of(doors))
            for name, angle in angles.items():
                self.rec.log(f"plots/door_angle/{name}", rr.Scalars(float(angle)))

    def _on_tf(self, msg: Any) -> None:
        self.tf.add_message(msg)
        for ts in msg.transforms:  # each at its own stamp, at most every TF_PERIOD_S per frame
            t = to_seconds(ts.header.stamp)
            if abs(t - self.last_tf.get(ts.child_frame_id, -np.inf)) < TF_PERIOD_S:
                continue
            self.last_tf[ts.child_frame_id] = t
            self.rec.set_time("sim_time", duration=t)
            tr, q = ts.transform.translation, ts.transform.rotation
            self.rec.log("tf", rr.Transform3D(translation=[tr.x, tr.y, tr.z], quaternion=[q.x, q.y, q.z, q.w],
                                               parent_frame=ts.header.frame_id, child_frame=ts.child_frame_id))

    def _on_odom(self, msg: Any) -> None:
        """The robot where its own odometry and map fix put it, beside the truth, and how far apart they are."""
        T_map_odom = self.tf.lookup("map", "odom", at=to_seconds(msg.header.stamp))
        if T_map_odom is None:
            return
        T = self.estimate = T_map_odom @ pose_matrix(msg.pose.pose)
        self.rec.log("world/estimate", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
        self.rec.log("world/estimate/base", rr.Arrows3D(origins=[[0, 0, 0.05]], vectors=[[0.4, 0, 0]],
                                                        colors=[[255, 160, 0]], labels=["estimate"]))
        if self.base_pose is not None:
            error = float(np.linalg.norm(T[:2, 3] - self.base_pose[:2, 3]))
            self.rec.log("plots/localisation_error_m", rr.Scalars(error))

    def _on_detections(self, msg: Any) -> None:
        self.rec.log("world/camera/image/detections", mindviews.detection_boxes(msg.detections))

    def _on_status(self, msg: Any) -> None:
        """The services' states as a log; a question the planner takes starts a new task."""
        if msg.service == "planner" and msg.state == "busy":
            self.task += 1
            self.rec.set_time("task", sequence=self.task)
            self.asked = self._asked_class(msg.detail)
        if msg.service == "planner" and msg.state in ("busy", "answered") and self.task:
            self.rec.log(f"tasks/task_{self.task:03d}", rr.TextDocument(msg.detail))  # the question, then its answer
        level = "INFO" if msg.state in ("ready", "busy", "mapping", "answered") else "WARN"
        self.rec.log(f"planner/{msg.service}", rr.TextLog(f"{msg.state}: {msg.detail}", level=level))

    @staticmethod
    def _asked_class(detail: str) -> int | None:
        from services.planner.question import QuestionError, parse_question
        from world.vocabulary import class_id

        try:
            return class_id(parse_question(detail.split(": ", 1)[-1]).object)
        except (QuestionError, KeyError, ValueError):
            return None

    def _on_map(self, msg: Any) -> None:
        """Maps on the floor: occupancy, the live map's classes and tracks, the memorial map's classes."""
        from services.mapping.messages import grid_spec, semantic_layers

        stream = getattr(msg, "kind", "") or "occupancy"
        t = to_seconds(msg.header.stamp)
        if stream != "memorial" and abs(t - self.last_map.get(stream, -np.inf)) < MAP_PERIOD_S:
            return  # the live maps come with every frame and scan; a picture a second of sim time shows them
        self.last_map[stream] = t
        if not hasattr(msg, "class_names"):  # an occupancy grid
            spec = grid_spec(msg.info)
            self.rec.log("world/maps/occupancy", mindviews.grid_map(mindviews.occupancy_gray(msg.data, spec), spec,
                                                                      -0.01))
            return
        layers = semantic_layers(msg)
        kind = "memorial" if layers.kind == "memorial" else "semantic"
        for c in mindviews.seen_classes(layers.probs):
            name = CLASS_NAMES[c]
            overlay = mindviews.class_overlay(layers.probs[..., c], mindviews.CLASS_RGB[name])
            self.rec.log(f"world/maps/{kind}/{mindviews.entity_name(name)}", mindviews.grid_map(overlay, layers.spec,
                                                                                               0.0))
        if kind == "memorial" and self.asked is not None:
            overlay = mindviews.class_overlay(layers.probs[..., self.asked], (255, 255, 0))
            self.rec.log("world/maps/memorial_of_the_asked_class", mindviews.grid_map(overlay, layers.spec, 0.005))
        if kind == "semantic":
            self.rec.log("world/tracks", mindviews.track_boxes(layers.tracks))

    def _world_pose(self, frame: str) -> np.ndarray | None:
        T_base = self.tf.lookup(BASE_LINK, frame)
        if T_base is None or self.base_pose is None:
            return None
        return self.base_pose @ T_base

    def _on_scan(self, msg: Any) -> None:
        """A scan placed where the robot thinks it is (the estimate; the truth before the first), at most every
        SCAN_PERIOD_S of sim time per laser and every SCAN_RAY_STEP-th ray: scans would be most of a recording."""
        t, frame = to_seconds(msg.header.stamp), msg.header.frame_id
        if abs(t - self.last_scan.get(frame, -np.inf)) < SCAN_PERIOD_S:
            return
        self.last_scan[frame] = t
        T_base = self.tf.lookup(BASE_LINK, frame)
        base = self.estimate if self.estimate is not None else self.base_pose
        if T_base is None or base is None:
            return
        T = base @ T_base
        ranges = np.asarray(msg.ranges, dtype=float)[::SCAN_RAY_STEP]
        angles = msg.angle_min + msg.angle_increment * SCAN_RAY_STEP * np.arange(len(ranges))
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
        self.rec.log(f"{self._camera_entity(msg)}/color", rr.Image(image_array(msg)).compress(JPEG_QUALITY))

    def _on_depth(self, msg: Any) -> None:
        self.rec.log("world/camera/image/depth", mindviews.depth_png(image_array(msg)))

    def _on_labels(self, msg: Any) -> None:
        classes = (image_array(msg) // LABEL_STRIDE).astype(np.uint16)
        self.rec.log("world/camera/image/labels", rr.SegmentationImage(classes))

    def close(self) -> dict[str, int]:
        """Flush and close the file; returns how many messages of each topic were recorded."""
        with self.lock:
            self.rec.flush()
            self.rec.disconnect()
            return dict(self.counts)


def record(bus: Bus, path: Path, duration: float, stop: threading.Event | None = None,
           labels: bool = False) -> dict[str, int]:
    """Record for `duration` seconds of wall time (or until `stop` is set); `labels`: the camera's instance labels
    too (the simulator's truth, raw: they are most of a recording's size)."""
    stop = stop or threading.Event()
    recorder = Recorder(bus, path, labels)
    stop.wait(duration)
    return recorder.close()
