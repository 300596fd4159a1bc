"""The robot's knowledge of its home's static layout: where receptacles are and where to look from.

The floor plan (walls, furniture, containers and their doors) is known to a robot that lives in the
home; objects are not: they are only ever known from this task's camera and from memory.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import ndimage

from services.manipulation.clearance import turn_clear
from services.manipulation.door_approach import door_approach
from services.manipulation.look import look_plan
from services.manipulation.sequence import DOOR_ANGLES, OPEN_ANGLES
from services.manipulation.unreachable import Unreachable
from services.planner import approach_store
from services.planner.navigator import START_FREE, route_lengths
from services.planner.search_order import Place
from services.planner.sightlines import (
    Segment,
    blockers,
    clear_of,
    interior_samples,
    leaf_corners,
    leaf_edges,
    visible_share,
)
from world.grid import GridSpec
from world.robot import ARM_TUCK, ROBOT_RADIUS, camera_in_base
from world.scene import Receptacle, Scene, box_corners_xy, door_hinge
from world.vocabulary import OPENABLE_RECEPTACLES, class_id

log = logging.getLogger(__name__)
FREE_RESOLUTION = 0.05
VIEW_DISTANCES = (0.95, 1.05, 1.15, 0.85, 1.3, 0.75, 1.5)  # base center to the region's front edge (m)
LEAVE_DISTANCES = tuple(round(0.05 * k, 2) for k in range(1, 13))  # backing off from an approach pose (m)
VIEW_SIDES = (0.0, 0.15, -0.15, 0.3, -0.3, 0.45, -0.45, 0.6, -0.6)
LOOK_DISTANCES = (0.55, 0.65, 0.75, 0.45)  # base center to the region's front edge for a closer look (m)
LOOK_SIDES = (0.0, 0.2, -0.2, 0.4, -0.4)
# Approach searches by (scene, clearance, container), shared by the layouts of one process (and, through
# `approach_store`, of every process): a search takes seconds to a minute per home.
_APPROACH_MEMO: dict[tuple[str, float, str], approach_store.Entry] = {}
TUCKED_CAMERA = camera_in_base(np.array(ARM_TUCK))[:3, 3]  # where the camera is at a viewpoint (base frame)
# support surfaces higher than this under the tucked camera are looked onto from the raised camera ("over"): at
# its tucked height (0.87 m) the camera sees them edge-on, the front objects hiding the rest; lower ones
# (the cabinets' floors) are looked into from the tucked place, 45° down, under their tops
OVER_DEPTH = 0.3
WIDE_OPENING = 1.2  # rad: a door opened less is re-grasped from a second base pose to open it this wide or
# wider (plan-view sight lines into the generated fridges: nothing at 0.9 rad, a quarter at 1.05, all at 1.2)...
WIDEN_BELOW_SHARE = 0.9  # ...if the camera sees less than this share of the interior past the first opening
WIDEN_SUFFIX = ">wider"  # approach-cache key of a container's re-grasp...
CLEAR_SUFFIX = ">clear"  # ...and of a search that keeps the base off the other doors' leaves
NEAR_SUFFIX = ">near"  # ...and of a re-grasp searched on the robot's side of the first opening's leaf
REGRASP_DETOUR = 0.5  # m: a re-grasp pose whose route from the approach pose, round the first opening's leaf,
# is longer than the straight line by more than this stands on the leaf's far side


@dataclass(frozen=True)
class Viewpoint:
    """Where the base stands (x, y, yaw) and how the camera points to see one receptacle; `fallback`, where
    `pose` stands in another door's swing, is the best pose off every other door's leaves (None: none, or
    not needed)."""

    receptacle: str
    kind: str
    pose: tuple[float, float, float]
    scan: str
    openable: bool
    container: str | None
    fallback: tuple[float, float, float] | None = None


def front_places(rec: Receptacle, distances: Sequence[float], sides: Sequence[float]) -> list[tuple[float, float]]:
    """Base positions in front of a receptacle's region: each distance off its front edge, at each sideways shift,
    distance by distance."""
    fx, fy = rec.front_xy()
    nx, ny = math.cos(rec.yaw), math.sin(rec.yaw)
    return [(fx + d * nx - side * ny, fy + d * ny + side * nx) for d in distances for side in sides]


def _left_at(container: str, planned: float | None) -> list[tuple[str, float]]:
    """(container, angle) for a door's planned first opening and each wider one the open primitive tries."""
    if planned is None:
        return []
    return [(container, a) for a in sorted({planned, *(a for a in DOOR_ANGLES if a > planned)})]


def _inflate(obstacle: np.ndarray, radius: float, resolution: float) -> np.ndarray:
    """Obstacle cells grown by a radius (Euclidean distance transform)."""
    return ndimage.distance_transform_edt(~obstacle) * resolution <= radius


class HomeLayout:
    """Static free space and one viewpoint per receptacle, from the home's scene file."""

    def __init__(self, scene: Scene, clearance: float = ROBOT_RADIUS + 0.05) -> None:
        self.scene = scene
        self.clearance = clearance
        r = scene.room
        self.spec = GridSpec.covering(0.0, 0.0, r.size_x, r.size_y, FREE_RESOLUTION)
        self._approach: dict[str, tuple[tuple[float, float, float] | None, float | None]] = {}  # by search key
        self._planned: dict[str, tuple[tuple[float, float, float] | None, float | None]] = {}  # first, re-grasp
        self.unseeable: dict[str, str] = {}
        self.unreachable: dict[str, str] = {}
        self._routes: dict[tuple[float, float], np.ndarray] = {}  # route lengths to a point, by the point
        self._looks: dict[tuple, tuple[float, float, float] | None] = {}  # closer-look pose, by receptacle, leaves

    @cached_property
    def obstacles(self) -> np.ndarray:
        """(H, W) cells under furniture and containers (walls are the grid's edge)."""
        xs, ys = self.spec.centers()
        occ = np.zeros(self.spec.shape, dtype=bool)
        for body in (*self.scene.furniture, *self.scene.containers):
            c, s = math.cos(body.yaw), math.sin(body.yaw)
            dx, dy = xs - body.center[0], ys - body.center[1]
            lx, ly = c * dx + s * dy, -s * dx + c * dy
            occ |= (np.abs(lx) <= body.size[0] / 2) & (np.abs(ly) <= body.size[1] / 2)
        occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
        return occ

    @cached_property
    def free(self) -> np.ndarray:
        """(H, W) cells where the base center may be."""
        return ~_inflate(self.obstacles, self.clearance, self.spec.resolution)

    def is_free(self, x: float, y: float) -> bool:
        """Whether a base center position is in free space."""
        r, c, inside = self.spec.cells_of(np.array([[x, y]]))
        return bool(inside[0] and self.free[r[0], c[0]])

    def viewpoint(self, rec: Receptacle) -> Viewpoint:
        """A free base pose facing a receptacle's front, and the scan that sees its region; in front of an
        open door, the pose that sees most of the interior past the leaf as planned, standing clear of it."""
        scan = "over" if rec.bottom > TUCKED_CAMERA[2] - OVER_DEPTH else "down"
        places = self._view_places(rec)
        best = self._best_view(rec, places)
        if best is None:
            raise ValueError(f"no free viewpoint in front of {rec.name!r} (kind {rec.kind})")
        others = self._other_leaves(rec.container or "")
        fallback = None
        if not self._off_leaves(best[0], best[1], others):  # past the other doors' leaves, wherever they are left
            walls = [w for c, a in others for w in leaf_edges(self.scene.container(c), a)]
            fallback = self._best_view(rec, [(x, y) for x, y in places if self._off_leaves(x, y, others)], walls)
        return Viewpoint(rec.name, rec.kind, best, scan, rec.kind in OPENABLE_RECEPTACLES, rec.container, fallback)

    def _best_view(self, rec: Receptacle, places: Sequence[tuple[float, float]], walls: Sequence[Segment] = ()
                   ) -> tuple[float, float, float] | None:
        """The place (facing the receptacle) that sees most of it past its own open door and the `walls`, first
        of equals."""
        openable = rec.kind in OPENABLE_RECEPTACLES and bool(rec.container)
        best, best_share = None, -1.0
        for x, y in places:
            pose = (x, y, math.atan2(rec.center[1] - y, rec.center[0] - x))
            share = self._open_view_share(rec, pose, walls=walls) if openable else self._view_share(rec, pose, walls)
            if share > best_share + 1e-9:
                best, best_share = pose, share
            if best_share >= 1.0:
                break
        return best if best_share >= 0.0 else None

    def _view_places(self, rec: Receptacle) -> list[tuple[float, float]]:
        """Free base positions in front of a receptacle, nearest to the preferred distance first: those where
        the base turns without the tucked arm touching anything (the door open as planned) if there are any."""
        free = [(x, y) for x, y in front_places(rec, VIEW_DISTANCES, VIEW_SIDES) if self.is_free(x, y)]
        leaves = self.open_leaves(rec.container) if rec.container else []
        turnable = [(x, y) for x, y in free if turn_clear(x, y, self.scene, leaves)]
        return turnable or free  # where no place lets the tucked arm turn, the free ones still may see

    def open_leaves(self, container: str) -> list[tuple[str, float]]:
        """(container, angle) for each angle its door may be left at once opened: the first planned opening
        and the wider ones the open primitive (or the re-grasp) tries from wherever the base really stands."""

        has_door = self.scene.container(container).door is not None
        return _left_at(container, self._approach_and_angle(container)[1] if has_door else None)

    def leave_pose(self, container: str, pose: tuple[float, float, float] | None = None
                   ) -> tuple[float, float, float] | None:
        """Where the base backs off to, straight from a pose at the door (default: the approach pose), before
        it turns with the door open (None: it can turn where it stands, or no pose nearby lets it)."""
        pose = pose or self.approach_pose(container)
        leaves = self.open_leaves(container)
        if pose is None or not leaves or turn_clear(pose[0], pose[1], self.scene, leaves):
            return None
        x, y, yaw = pose
        for d in LEAVE_DISTANCES:
            bx, by = x - d * math.cos(yaw), y - d * math.sin(yaw)
            if not self.is_free(bx, by):
                break
            if turn_clear(bx, by, self.scene, leaves):
                return bx, by, yaw
        return None

    def _open_view_share(self, rec: Receptacle, pose: tuple[float, float, float], angle: float | None = None,
                         walls: Sequence[Segment] = ()) -> float:
        """The share of the interior seen from a base pose past the door opened as planned (or to `angle`) and
        the `walls` (-1: the base would stand in the way of the leaf at the first planned or a wider opening)."""
        angle = self.opening(rec.container) if angle is None else angle
        if angle is None:
            return 0.0
        container = self.scene.container(rec.container)
        leaves = self.open_leaves(container.name)
        if not all(clear_of(leaf_corners(container, a), pose[:2], ROBOT_RADIUS) for _, a in leaves):
            return -1.0
        return self._view_share(rec, pose, [*blockers(container, angle), *walls])

    @staticmethod
    def _view_share(rec: Receptacle, pose: tuple[float, float, float], walls: Sequence[Segment]) -> float:
        """The share of a receptacle's footprint the tucked camera at a base pose sees past the walls."""
        if not walls:
            return 1.0
        x, y, yaw = pose
        c, s = math.cos(yaw), math.sin(yaw)
        cx, cy = TUCKED_CAMERA[:2]
        camera = np.array([x + c * cx - s * cy, y + s * cx + c * cy])
        return visible_share(camera, interior_samples(rec), walls)

    def look_pose(self, name: str, leaves: Sequence[tuple[str, float]] = ()) -> tuple[float, float, float] | None:
        """A free base pose near a receptacle's front, facing it, where the base turns clear and the arm reaches
        a closer look from the tucked arm, the doors in `leaves` open at their angles (a container's interior:
        its own door as it was left); None: none. Searched once per receptacle and leaves."""
        key = (name, tuple((c, round(a, 2)) for c, a in leaves))
        if key not in self._looks:
            self._looks[key] = self._search_look_pose(self.scene.receptacle(name), list(leaves))
        return self._looks[key]

    def _search_look_pose(self, rec: Receptacle, leaves: list[tuple[str, float]]
                          ) -> tuple[float, float, float] | None:
        if rec.kind in OPENABLE_RECEPTACLES and not any(c == rec.container for c, _ in leaves):
            return None  # a closed container: nothing to look into
        corners = [leaf_corners(self.scene.container(c), a) for c, a in leaves]
        for x, y in front_places(rec, LOOK_DISTANCES, LOOK_SIDES):
            if not (self.is_free(x, y) and turn_clear(x, y, self.scene, leaves)
                    and all(clear_of(c, (x, y), ROBOT_RADIUS) for c in corners)):
                continue
            pose = (x, y, math.atan2(rec.center[1] - y, rec.center[0] - x))
            try:
                look_plan(self.scene, rec.name, pose, np.array(ARM_TUCK), leaves)
            except Unreachable:
                continue
            return pose
        return None

    @cached_property
    def viewpoints(self) -> dict[str, Viewpoint]:
        """One viewpoint per receptacle that has one, by receptacle name (the others are logged and skipped)."""
        out = {}
        for rec in self.scene.receptacles:
            try:
                out[rec.name] = self.viewpoint(rec)
            except ValueError as exc:
                self.unseeable[rec.name] = str(exc)
                log.warning("%s: the robot cannot look at it", exc)
        return out

    def receptacle_cells(self, name: str, spec: GridSpec) -> np.ndarray:
        """(H, W) cells of a grid under a receptacle's region (at least its center cell)."""
        return self.receptacle_distance(name, spec) == 0.0

    def receptacle_distance(self, name: str, spec: GridSpec) -> np.ndarray:
        """(H, W) plan distance (m) from each cell's center to a receptacle's region: 0 under it, and at
        its center cell."""
        rec = self.scene.receptacle(name)
        corners = box_corners_xy(rec.center, rec.size, rec.yaw)
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        xs, ys = spec.centers()
        dx = np.maximum(np.maximum(lo[0] - xs, xs - hi[0]), 0.0)
        dy = np.maximum(np.maximum(lo[1] - ys, ys - hi[1]), 0.0)
        dist = np.hypot(dx, dy)
        r, c, inside = spec.cells_of(np.array([rec.center[:2]]))
        if inside[0]:
            dist[r[0], c[0]] = 0.0
        return dist

    def region_holders(self, region: np.ndarray, names: Sequence[str], spec: GridSpec,
                       margin: float) -> dict[str, np.ndarray]:
        """The cells of a region each of the named receptacles holds: those under it (a cell under several,
        e.g. a sink over a cabinet, is held by each), and each cell under none of them by the nearest one
        within `margin` (the first named on a tie: an object near a small receptacle's edge spills into the
        next cell). Receptacles that hold none are left out."""
        if not names or not region.any():
            return {}
        dist = np.stack([self.receptacle_distance(n, spec) for n in names])
        under = dist == 0.0
        spill = region & ~under.any(axis=0) & (dist.min(axis=0) <= margin + 1e-9)
        nearest = dist.argmin(axis=0)
        held = {n: (under[i] & region) | (spill & (nearest == i)) for i, n in enumerate(names)}
        return {n: cells for n, cells in held.items() if cells.any()}

    def approach_pose(self, container: str) -> tuple[float, float, float] | None:
        """Where the base stands to open a container's door widest (None: no pose opens it at all)."""
        return self._approach_and_angle(container)[0]

    def widen_pose(self, container: str) -> tuple[float, float, float] | None:
        """Where the base stands to re-grasp a door opened less than WIDE_OPENING and open it wider (None: the
        first opening is wide enough, or no pose opens it further)."""
        return self._widening(container)[0]

    def first_opening(self, container: str) -> float:
        """How wide the first opening of a door may go (rad; 0: as wide as the base pose allows): the angle
        its re-grasp was planned from, if it has one (a first opening that went further, the base standing a
        centimetre off the searched pose, can leave the held door where the re-grasp locks the wrist)."""
        if self.widen_pose(container) is None:
            return 0.0
        return self._approach_and_angle(container)[1] or 0.0

    def opening(self, container: str) -> float | None:
        """The widest angle the door is planned to open to, with the re-grasp if it has one (None: it cannot be)."""
        first = self._approach_and_angle(container)[1]
        wider = self._widening(container)[1]
        return wider if wider is not None else first

    def _approach_and_angle(self, container: str) -> tuple[tuple[float, float, float] | None, float | None]:
        """The approach pose for the widest opening any pose allows, and that opening."""
        if container not in self._planned:
            self._planned[container] = self._search_clear(container, container, DOOR_ANGLES, 0.0)
        return self._planned[container]

    def _widening(self, container: str) -> tuple[tuple[float, float, float] | None, float | None]:
        """The re-grasp pose and the angle it opens the door to from the first opening, if that is narrow."""
        key = container + WIDEN_SUFFIX
        if key not in self._planned:
            first = self._approach_and_angle(container)[1]
            narrow = first is not None and first < WIDE_OPENING - 1e-9 \
                and self._seen_at(container, first) < WIDEN_BELOW_SHARE
            wider = [a for a in OPEN_ANGLES if a >= WIDE_OPENING - 1e-9]
            found = self._search_clear(key, container, wider, first) if narrow else (None, None)
            if found[0] is not None:
                found = self._near_side(key, container, wider, first, found)
            self._planned[key] = found
        return self._planned[key]

    def _near_side(self, key: str, container: str, angles: Sequence[float], first: float,
                   found: tuple[tuple[float, float, float], float | None]
                   ) -> tuple[tuple[float, float, float], float | None]:
        """A re-grasp pose on the robot's side of the door opened to `first`, if the one found stands across
        the leaf and one on this side opens the door to one of `angles`: in home_025 the widest re-grasp of
        a cabinet stood beyond the leaf, which closed the way between the counter and a table, and each visit
        drove 5 m round the table there and 5 m back (54 steps) to open it 1.5 rad instead of 1.2."""
        approach = self.approach_pose(container)
        assert approach is not None  # a re-grasp is only searched for a door that opens
        near = self.reachable_near(approach[:2], [(container, first)], REGRASP_DETOUR)
        if self._cell_of(near, found[0][:2]):
            return found
        closer = self._search_clear(key + NEAR_SUFFIX, container, angles, first, near)
        return closer if closer[0] is not None else found

    def reachable_near(self, start: tuple[float, float], leaves: Sequence[tuple[str, float]], slack: float
                       ) -> np.ndarray:
        """(H, W) free cells whose route from `start`, round furniture and these open leaves, is at most
        `slack` longer than the straight line."""
        free = self.free.copy()
        for name, angle in leaves:
            free &= self._farther_than(leaf_corners(self.scene.container(name), angle), self.clearance)
        free |= self._around(*start)  # the robot got there (plan_path)
        r, c, _ = self.spec.cells_of(np.array([start]))
        route = route_lengths(free, (int(r[0]), int(c[0]))) * self.spec.resolution
        xs, ys = self.spec.centers()
        return route <= np.hypot(xs - start[0], ys - start[1]) + slack

    def detour_by_leaf(self, start: tuple[float, float], goal: tuple[float, float], container: str) -> float:
        """How much longer (m) the route from `start` to `goal` round the furniture is with the container's door
        left at its planned opening (inf: the leaf closes the way)."""
        r, c, _ = self.spec.cells_of(np.array([start, goal]))
        s, g = (int(r[0]), int(c[0])), (int(r[1]), int(c[1]))
        ends = self._around(*start) | self._around(*goal)
        free = self.free | ends
        angle = self.opening(container)
        leaf = free if angle is None else \
            free & (self._farther_than(leaf_corners(self.scene.container(container), angle), self.clearance) | ends)
        return float(route_lengths(leaf, s)[g] - route_lengths(free, s)[g]) * self.spec.resolution

    def way_to(self, x: float, y: float, place: Place) -> float:
        """Metres of the shortest route round the furniture (doors shut) from (x, y) to a place's viewpoint,
        on the layout's grid; the straight line from where the grid has no route (off the free space)."""
        route = self._routes_to(place.x, place.y)
        r, c, inside = self.spec.cells_of(np.array([[x, y]]))
        metres = float(route[r[0], c[0]]) if inside[0] else math.inf
        straight = math.hypot(place.x - x, place.y - y)
        return metres if math.isfinite(metres) else straight

    def _routes_to(self, x: float, y: float) -> np.ndarray:
        """(H, W) metres of the shortest route from every free cell to (x, y) (kept per point)."""
        key = (round(x, 3), round(y, 3))
        if key not in self._routes:
            free = self.free | self._around(x, y)
            r, c, _ = self.spec.cells_of(np.array([[x, y]]))
            self._routes[key] = route_lengths(free, (int(r[0]), int(c[0]))) * self.spec.resolution
        return self._routes[key]

    def _around(self, x: float, y: float) -> np.ndarray:
        """(H, W) cells within START_FREE of a point: a base standing there got there, inflation or not."""
        xs, ys = self.spec.centers()
        return np.hypot(xs - x, ys - y) <= START_FREE

    def _farther_than(self, corners: np.ndarray, radius: float) -> np.ndarray:
        """(H, W) cells whose centers lie farther than `radius` from a polygon's edges (a door leaf is too thin
        for the cells it covers to stand for it)."""
        xs, ys = self.spec.centers()
        far = np.ones(self.spec.shape, dtype=bool)
        for a, b in zip(corners, np.roll(corners, -1, axis=0), strict=True):
            ab = b - a
            t = np.clip(((xs - a[0]) * ab[0] + (ys - a[1]) * ab[1]) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
            far &= np.hypot(xs - a[0] - t * ab[0], ys - a[1] - t * ab[1]) > radius
        return far

    def _cell_of(self, cells: np.ndarray, xy: Sequence[float]) -> bool:
        """Whether a point lies in a cell set of the layout's grid."""
        r, c, inside = self.spec.cells_of(np.array([xy[:2]]))
        return bool(inside[0] and cells[r[0], c[0]])

    def _seen_at(self, container: str, angle: float) -> float:
        """The least share of a container's receptacle interiors its best viewpoint places see past the door
        opened to `angle`."""
        shares = []
        for rec in self.scene.receptacles:
            if rec.container != container:
                continue
            places = self._view_places(rec)
            shares.append(max((self._open_view_share(rec, (x, y, math.atan2(rec.center[1] - y, rec.center[0] - x)),
                                                     angle) for x, y in places), default=0.0))
        return min(shares, default=1.0)

    def _search_clear(self, key_name: str, container: str, angles: Sequence[float], start: float,
                      within: np.ndarray | None = None) -> tuple[tuple[float, float, float] | None, float | None]:
        """`_search`, and again with the base kept off the other doors' open leaves if the pose it found
        stands where one of them may be left open (the robot leaves doors open it looked behind)."""
        pose, angle = self._search(key_name, container, angles, start, within=within)
        others = self._other_leaves(container)
        if pose is None or self._off_leaves(pose[0], pose[1], others):
            return pose, angle
        return self._search(key_name + CLEAR_SUFFIX, container, angles, start, others, within)

    def _other_leaves(self, container: str) -> list[tuple[str, float]]:
        """The leaves of the other doors at every angle they may be left at (from their own first search)."""
        out = []
        for c in self.scene.containers:
            if c.name != container and c.door is not None:
                out += _left_at(c.name, self._search(c.name, c.name, DOOR_ANGLES, 0.0)[1])
        return out

    def _off_leaves(self, x: float, y: float, leaves: Sequence[tuple[str, float]]) -> bool:
        """Whether the base at (x, y) keeps the layout's clearance from door leaves at these angles."""
        return all(clear_of(leaf_corners(self.scene.container(c), a), (x, y), self.clearance) for c, a in leaves)

    def _search(self, key_name: str, container: str, angles: Sequence[float], start: float,
                avoid: Sequence[tuple[str, float]] = (), within: np.ndarray | None = None
                ) -> tuple[tuple[float, float, float] | None, float | None]:
        """A door approach search (from the door at `start`, the base off the `avoid` leaves and, if given, on
        the `within` cells), memoised per process and kept on disk by `key_name`."""
        if key_name not in self._approach:
            key = (self._scene_key, self.clearance, key_name)
            if key not in _APPROACH_MEMO:
                entry = approach_store.load(*key)
                if entry is None:
                    hinge = door_hinge(self.scene.container(container))

                    def free(x: float, y: float) -> bool:
                        return self.is_free(x, y) and self._off_leaves(x, y, avoid) \
                            and (within is None or self._cell_of(within, (x, y)))

                    try:
                        entry = (*door_approach(hinge, angles, self.scene, free=free, start=start), "")
                    except Unreachable as exc:
                        entry = (None, None, str(exc))
                    approach_store.save(*key, entry)
                _APPROACH_MEMO[key] = entry
            pose, angle, reason = _APPROACH_MEMO[key]
            self._approach[key_name] = (pose, angle)
            if reason:
                self.unreachable[key_name] = reason
        return self._approach[key_name]

    @cached_property
    def _scene_key(self) -> str:
        """The scene as text: the approach search is a pure function of it (and of the clearance)."""
        return self.scene.model_dump_json()

    def approach_cache(self) -> dict[str, approach_store.Entry]:
        """The door approach poses searched so far with their opening (None: no pose opens it) and why not."""
        return {c: (pose, angle, self.unreachable.get(c, "")) for c, (pose, angle) in self._approach.items()}

    def seed_approach(self, cache: dict[str, approach_store.Entry]) -> None:
        """Take approach poses searched by another layout of the same home (the search is a pure function)."""
        for container, (pose, angle, reason) in cache.items():
            self._approach.setdefault(container, (pose, angle))
            if pose is None and reason:
                self.unreachable.setdefault(container, reason)

    def receptacles_of(self, kind: str) -> list[str]:
        """Names of the receptacles of one kind (e.g. several cabinets)."""
        return [r.name for r in self.scene.receptacles if r.kind == kind]

    def class_of(self, name: str) -> int:
        """Class id of a receptacle's kind."""
        return class_id(self.scene.receptacle(name).kind)
