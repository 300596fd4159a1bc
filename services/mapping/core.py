"""The mapping core: odometry (fixed against the layout), occupancy and the live semantic map of one task,
with a sim-time barrier.

Numpy in, numpy out; the memorial store and the bus live in the node.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from services.mapping.localise import Fix, LayoutLocaliser
from services.mapping.occupancy import OccupancyGrid2D
from services.mapping.odometry import LaserOdometry, OdometryEstimate, se2_matrix, se2_of
from services.mapping.relocalise import Relocalisation, Relocaliser
from services.mapping.semantic import CameraView, SemanticMap
from services.mapping.settings import MappingCoreSettings
from world.camera import backproject, reference_stride
from world.detection import Detection
from world.geometry import Solid
from world.grid import GridSpec
from world.vocabulary import CLASS_NAMES

HISTORY = 2000  # odometry poses kept for lookups by stamp
EPS = 1e-6


@dataclass(frozen=True)
class Scan:
    """One laser's scan in a form the cores use: ranges, beam angles, max range."""

    ranges: np.ndarray
    angles: np.ndarray
    range_max: float


def home_grids(settings: MappingCoreSettings, room_x: float, room_y: float) -> tuple[GridSpec, GridSpec]:
    """Semantic and occupancy grids covering the room plus a margin."""
    m = settings.grid.margin
    semantic = GridSpec.covering(-m, -m, room_x + m, room_y + m, settings.grid.semantic_resolution)
    occupancy = GridSpec.covering(-m, -m, room_x + m, room_y + m, settings.grid.occupancy_resolution)
    return semantic, occupancy


class MappingCore:
    """Everything mapping knows about the current task; `settings` is the core's plain model (it reads no
    environment)."""

    def __init__(self, settings: MappingCoreSettings, semantic_spec: GridSpec, occupancy_spec: GridSpec,
                 T_base_lasers: Mapping[str, np.ndarray], T_map_dock: np.ndarray,
                 layout: Sequence[Solid] = ()) -> None:
        self.settings = settings
        self.T_base_lasers = dict(T_base_lasers)
        self.odometry = LaserOdometry(settings.odometry, self.T_base_lasers, T_map_dock)
        self.localiser = self._localiser(layout)
        relocate = settings.relocalisation
        self.relocaliser = (Relocaliser(self.localiser, relocate) if self.localiser is not None and relocate.enabled
                            else None)
        self.anchors: list[tuple[float, tuple[float, float, float], Relocalisation]] = []  # (t, hint, found)
        self.occupancy = OccupancyGrid2D(occupancy_spec, settings.occupancy)
        self.semantic = SemanticMap(semantic_spec, len(CLASS_NAMES), settings.semantic.core())
        self.begin_task(T_map_dock, None)

    def begin_task(self, T_map_dock: np.ndarray, initial_probs: np.ndarray | None) -> None:
        """Fresh odometry from the dock, empty occupancy, live map empty or from `initial_probs`."""
        self.odometry.reset(T_map_dock)
        self.occupancy.reset()
        if initial_probs is None:
            self.semantic.reset()
        else:
            self.semantic.init_from(initial_probs)
        self.poses: list[tuple[float, np.ndarray]] = [(-1.0, self.odometry.T_map_odom.copy())]
        self.last_scan_t = -np.inf
        self.last_frame_t = -np.inf
        self.estimate: OdometryEstimate | None = None
        self.next_fix = -np.inf
        self.fixes: list[tuple[float, Fix]] = []
        self.fix_settled = False  # the last fix moved the pose by less than `localisation.settled_shift`
        self.anchored = False  # the first scans of the task have been checked against the start pose given

    def _localiser(self, layout: Sequence[Solid]) -> LayoutLocaliser | None:
        """The layout's outline in the lasers' plane, if localisation is on and a layout is given."""
        s = self.settings.localisation
        if not s.enabled or not layout:
            return None
        return LayoutLocaliser.at_lasers(layout, self.T_base_lasers, s)

    def _localise(self, t: float, est: OdometryEstimate) -> OdometryEstimate:
        """Correct the odometry's drift against the layout, once per `localisation.period` of sim time; while
        the base rests (scans unregistered) only until the fixes settle."""
        if self.localiser is None or t < self.next_fix or (self.fix_settled and not est.registered):
            return est
        self.next_fix = t + self.settings.localisation.period
        fix = self.localiser.fix(self.odometry)
        self.fix_settled = fix is None or fix.within(self.settings.localisation.settled_shift)
        if fix is None:
            return est
        self.fixes.append((t, fix))
        return self.odometry.last or est

    def _anchor(self, t: float, est: OdometryEstimate) -> OdometryEstimate:
        """Check the task's start pose against the layout with its first scans; if they do not fit there,
        re-anchor odometry where they fit (a restarted mapping, a robot not back at its dock)."""
        cloud = self.odometry.last_cloud[:, :2]
        if self.relocaliser is None or len(cloud) < self.localiser.settings.min_points:
            self.anchored = self.relocaliser is None
            return est
        self.anchored = True
        hint = se2_of(est.T_map_base)
        if not self.relocaliser.doubts(cloud, hint) or (found := self.relocaliser.search(cloud)) is None:
            return est
        correction = se2_matrix(*found.pose) @ np.linalg.inv(se2_matrix(*hint))
        self.odometry.correct(*se2_of(correction))
        self.anchors.append((t, hint, found))
        return self.odometry.last or est

    def add_scans(self, t: float, scans: Mapping[str, Scan]) -> OdometryEstimate:
        """Odometry from the scans of one instant (fixed against the layout), then the occupancy grid from the
        estimated laser poses."""
        unknown = set(scans) - set(self.T_base_lasers)
        if unknown:
            raise ValueError(f"scans from unknown laser frames {sorted(unknown)}; known: {sorted(self.T_base_lasers)}")
        est = self.odometry.add_scans(t, {f: (s.ranges, s.angles) for f, s in scans.items()})
        if not self.anchored:
            est = self._anchor(t, est)
        est = self._localise(t, est)
        for frame, s in scans.items():
            self.occupancy.integrate(est.T_map_base @ self.T_base_lasers[frame], s.ranges, s.angles, s.range_max)
        self.poses.append((t, est.T_map_base))
        del self.poses[:-HISTORY]
        self.last_scan_t = max(self.last_scan_t, t)
        self.estimate = est
        return est

    def pose_at(self, t: float) -> np.ndarray | None:
        """T_map_base at stamp t if odometry has reached it (the latest pose not after t)."""
        if not self.poses or self.poses[-1][0] < t - EPS:
            return None
        for stamp, T in reversed(self.poses):
            if stamp <= t + EPS:
                return T
        return self.poses[0][1]

    def add_frame(self, t: float, detections: list[Detection], T_map_optical: np.ndarray, depth: np.ndarray,
                  K: np.ndarray) -> np.ndarray:
        """Integrate one camera frame's detections and its depth (for coverage); returns its footprint."""
        points = backproject(depth, K, T_map_optical, reference_stride(depth.shape))  # 160x120 density
        near = np.linalg.norm(points - T_map_optical[:3, 3], axis=1) <= self.settings.coverage_range
        footprint = self.semantic.update(detections, points[near], CameraView(depth, K, T_map_optical))
        self.last_frame_t = max(self.last_frame_t, t)
        return footprint

    def integrated(self, t: float) -> bool:
        """Whether everything stamped up to t has been integrated (the barrier of lockstep episodes)."""
        s = self.settings
        return self.last_scan_t > t - s.laser_period + EPS and self.last_frame_t > t - s.camera_period + EPS
