"""Maps and odometry as ROS 2 messages, and back (for clients such as the planner and viewers)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from bus.rosmsg import header, point_msg, pose_msg, time_msg, to_seconds, vector_msg
from schemas import registry
from schemas.types import new
from services.mapping.places import PlaceEvidence
from services.mapping.semantic import ObjectTrack
from world.grid import GridSpec
from world.vocabulary import CLASS_NAMES


def map_info(t: float, spec: GridSpec) -> Any:
    """nav_msgs/MapMetaData of a grid (origin at its bottom-left corner, no rotation)."""
    origin = np.eye(4)
    origin[:2, 3] = (spec.origin_x, spec.origin_y)
    return new("nav_msgs/msg/MapMetaData", map_load_time=time_msg(t), resolution=float(spec.resolution),
               width=spec.width, height=spec.height, origin=pose_msg(origin))


def grid_spec(info: Any) -> GridSpec:
    """GridSpec of a nav_msgs/MapMetaData."""
    return GridSpec(info.origin.position.x, info.origin.position.y, float(info.resolution), info.width, info.height)


def occupancy_msg(t: float, spec: GridSpec, data: np.ndarray) -> Any:
    """nav_msgs/OccupancyGrid from int8 cells (-1 unknown, 0..100), row-major from the origin."""
    return new(registry.OCCUPANCY_GRID, header=header(t, "map"), info=map_info(t, spec),
               data=np.asarray(data, dtype=np.int8).reshape(-1))


def odometry_msg(t: float, T_odom_base: np.ndarray, vx: float, wz: float) -> Any:
    """nav_msgs/Odometry of base_link in odom with a planar velocity."""
    cov = np.zeros(36)
    pose = new("geometry_msgs/msg/PoseWithCovariance", pose=pose_msg(T_odom_base), covariance=cov)
    lin = new("geometry_msgs/msg/Vector3", x=float(vx), y=0.0, z=0.0)
    ang = new("geometry_msgs/msg/Vector3", x=0.0, y=0.0, z=float(wz))
    twist = new("geometry_msgs/msg/TwistWithCovariance",
                twist=new("geometry_msgs/msg/Twist", linear=lin, angular=ang), covariance=cov.copy())
    return new(registry.ODOMETRY, header=header(t, "odom"), child_frame_id="base_link", pose=pose, twist=twist)


@dataclass
class SemanticLayers:
    """A semantic map as arrays: probabilities (H, W, C) by class id, coverage (H, W), and its metadata."""

    spec: GridSpec
    probs: np.ndarray
    coverage: np.ndarray
    kind: str = "live"
    home: str = ""
    tasks: int = 0
    decay_lambda: float = 0.0
    decay_mode: str = ""
    tracks: tuple[Any, ...] = ()  # the instances that count (live maps)
    stamp: float = 0.0
    containment_margin: float = 0.0  # m: slack on a receptacle footprint in containment tests


def live_layers(sem: Any, home: str, tasks: int, stamp: float) -> SemanticLayers:
    """A live semantic map's layers: probabilities, coverage, the tracks that count by its own settings and
    its containment slack (so that a client counts and judges containment as the map does)."""
    return SemanticLayers(sem.spec, sem.probs, sem.coverage, "live", home, tasks, stamp=stamp,
                          tracks=tuple(track_msgs(sem.tracks())), containment_margin=sem.settings.xy_margin)


def semantic_msg(layers: SemanticLayers) -> Any:
    """iqa_msgs/SemanticMap of semantic layers (float32 data laid out [class][row][col])."""
    probs = np.asarray(layers.probs, dtype=np.float32)
    if probs.shape != (*layers.spec.shape, len(CLASS_NAMES)):
        raise ValueError(f"semantic map shape {probs.shape} does not match grid {layers.spec.shape} "
                         f"x {len(CLASS_NAMES)} classes")
    data = np.ascontiguousarray(np.moveaxis(probs, 2, 0)).reshape(-1)
    return new(
        registry.SEMANTIC_MAP, header=header(layers.stamp, "map"), kind=layers.kind, home=layers.home,
        tasks=layers.tasks, decay_lambda=float(layers.decay_lambda), decay_mode=layers.decay_mode,
        info=map_info(layers.stamp, layers.spec), class_names=list(CLASS_NAMES), data=data,
        coverage=np.asarray(layers.coverage, dtype=np.uint8).reshape(-1), tracks=list(layers.tracks),
        containment_margin=float(layers.containment_margin),
    )


def semantic_layers(msg: Any) -> SemanticLayers:
    """Semantic layers of an iqa_msgs/SemanticMap; raises ValueError if sizes do not agree."""
    spec = grid_spec(msg.info)
    n = len(msg.class_names)
    if len(msg.data) != n * spec.width * spec.height or len(msg.coverage) != spec.width * spec.height:
        raise ValueError(f"semantic map data size {len(msg.data)} / coverage {len(msg.coverage)} do not match "
                         f"{n} classes on a {spec.width}x{spec.height} grid")
    probs = np.moveaxis(np.asarray(msg.data, dtype=np.float32).reshape(n, spec.height, spec.width), 0, 2)
    coverage = np.asarray(msg.coverage, dtype=np.uint8).reshape(spec.shape).astype(bool)

    return SemanticLayers(spec, probs, coverage, msg.kind, msg.home, msg.tasks, msg.decay_lambda, msg.decay_mode,
                          tuple(msg.tracks), to_seconds(msg.header.stamp),
                          float(msg.containment_margin))


def track_msgs(tracks: Iterable[ObjectTrack]) -> list[Any]:
    """iqa_msgs/ObjectTrack messages of semantic-map tracks."""
    return [new(registry.OBJECT_TRACK, class_id=int(t.cls_id), position=point_msg(t.position),
                extent=vector_msg(t.extent),
                observations=int(t.observations), inner_points=int(t.inner_points), score=float(t.score),
                in_view=int(t.in_view))
            for t in tracks]


def tracks_from_msgs(msgs: Iterable[Any]) -> list[ObjectTrack]:
    """Semantic-map tracks of iqa_msgs/ObjectTrack messages (for evidence queries on a client)."""
    return [ObjectTrack(int(m.class_id), np.array([m.position.x, m.position.y, m.position.z]),
                        np.array([m.extent.x, m.extent.y, m.extent.z]), observations=int(m.observations),
                        score=float(m.score), inner_points=int(m.inner_points), in_view=int(m.in_view))
            for m in msgs]


def places_response(evidence: PlaceEvidence, message: str = "place evidence") -> Any:
    """The iqa_msgs/GetPlaces response of a home's place evidence (found flattened row by row)."""
    return new(f"{registry.GET_PLACES}_Response", success=True, message=message, tasks=evidence.n,
               num_classes=evidence.num_classes, receptacles=list(evidence.receptacles),
               looked=np.asarray(evidence.looked, dtype=np.float64),
               found=np.asarray(evidence.found, dtype=np.float64).reshape(-1))


def places_from_response(resp: Any, lam: float) -> PlaceEvidence:
    """Place evidence of an iqa_msgs/GetPlaces response; ValueError if its sizes or values do not agree."""
    names, c = tuple(resp.receptacles), int(resp.num_classes)
    looked, found = np.asarray(resp.looked, dtype=np.float64), np.asarray(resp.found, dtype=np.float64)
    if looked.size != len(names) or found.size != len(names) * c:
        raise ValueError(f"place evidence of {looked.size} looks and {found.size} finds does not match "
                         f"{len(names)} receptacles and {c} classes")
    if not (np.isfinite(looked).all() and np.isfinite(found).all()):
        raise ValueError("place evidence must be finite")
    return PlaceEvidence(names, c, lam, looked, found.reshape(len(names), c), int(resp.tasks))
