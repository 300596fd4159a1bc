"""The live semantic map of one task: per-cell class probabilities, coverage and 3D object tracks.

Update rule (IQA's moving average of detection scores). For every camera frame, the frame's
footprint F is the set of cells holding at least `min_points_seen` of the frame's valid depth points
(back-projected to the map, any height) plus the cells under a detection's 3D box. For every cell in
F and every class c:

    probs[cell, c] <- (1 - alpha) * probs[cell, c] + alpha * s[cell, c]

where s is the highest score of the frame's class-c detections whose 3D box covers the cell, and 0
where the cell was seen but c was not detected there. Cells outside F keep their values, and so do
the cells under an object track of class c for class c when the frame did not have the track in view
(see "in view" below): a frame whose depth points in a cell hit a cabinet's side, a counter above a
shelf or an open door's leaf says nothing of the bowl seen on that shelf before. With alpha = 0.5 a
cell seen with a detection in n consecutive frames reaches 1 - 0.5^n.

Coverage: a cell is covered once it has been in a frame's footprint. Depth points are hits of the
camera's rays, so a covered cell is one the camera had line of sight to (at some height).

Tracks: detections become 3D instances (`ObjectTrack`) merged across frames. Objects of one class
are assigned one-to-one per frame (two detections of one frame are two instances) to the nearest
track within `object_merge_radius`, or whose footprint overlaps theirs by `object_merge_overlap` (a
partial view's center lies off the whole's); unmatched ones open new tracks. Two tracks of a class
that were never seen in one frame and drift within those limits are fused. Receptacles of one class
are joined when their boxes come within `receptacle_merge_gap`; their box is the union of what was
seen, since each view shows only part of them (a sink's front face from afar and a patch of its top
from near need not touch).

Which tracks count: at least `min_observations` observations, not outweighed by another class's
track at the same place, and detected in at least `min_detection_rate` of the frames that had the
track in view. A frame has a track in view when its center projects into the image at least
`view_margin_px` from the border, the track would span `view_min_pixels` there, and the frame's depth
at that pixel does not end `view_depth_tolerance` (plus the track's half size) short of it (nothing
in front). A learned detector's false positives flicker: a few detections over many frames that
show the place; a real object is detected in most of them.

Containment (IQUAD's "in"): an object is in a fridge, microwave or cabinet when its center lies over
the container's box and its bottom below the box's top (on top of it is not in it); it is in a sink,
stove burner, table top or garbage can when it is inside that box or stands on its top. The answer
is unknown (None) until a receptacle of the class has been looked into: enough depth points inside
its box (openable) or just over its top (open ones). A closed door shows only its front face, whose
box has no inside.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from world.camera import pixel_scale
from world.detection import Detection
from world.grid import GridSpec
from world.vocabulary import CLASS_IDS, OPENABLE_RECEPTACLES, RECEPTACLE_IDS

OPENABLE_IDS = frozenset(CLASS_IDS[n] for n in OPENABLE_RECEPTACLES)


@dataclass(frozen=True)
class SemanticMapSettings:
    """Update weight, coverage and track-merging parameters of the semantic map (metres)."""

    alpha: float = 0.5  # moving-average weight of the newest frame, in (0, 1]
    min_points_seen: int = 3  # depth points that make a cell seen in one frame
    min_score: float = 0.3  # detections below this score do not open or update tracks
    object_merge_radius: float = 0.15  # max 3D distance of a detection to its object track...
    object_merge_overlap: float = 0.5  # ...or min footprint overlap (of the smaller box) to merge anyway
    receptacle_merge_gap: float = 0.5  # max gap between same-class receptacle boxes that are joined
    min_observations: int = 2  # observations before a track counts
    min_detection_rate: float = 0.5  # share of the frames that had a track in view that must have detected it
    min_track_score: float = 0.0  # mean detection score a track needs to count (0: any; the oracle scores 1)
    view_min_pixels: float = 6.0  # a track smaller than this in an image is not in view there (160x120 pixels)
    view_margin_px: int = 2  # a track centered nearer the image border than this is not in view (160x120 pixels)
    view_depth_tolerance: float = 0.03  # depth this much (plus half the track's size) short of it: occluded
    exclusive_radius: float = 0.035  # object tracks of two classes closer than this (xy) are one object: the
    # better-supported class holds it (no two objects' centers are this close: the thinnest, a knife and a
    # fork side by side, are 3.75 cm apart)
    xy_margin: float = 0.03  # slack on a receptacle box's footprint in containment tests
    top_tolerance: float = 0.03  # an object bottom this far below a receptacle top still is on top
    support_gap: float = 0.15  # max height of an object bottom above the receptacle top it stands on
    inner_margin: float = 0.05  # a receptacle box shrunk by this much bounds its interior / top surface
    min_inner_points: int = 20  # depth points seen there before a receptacle counts as looked into

    def __post_init__(self) -> None:
        if not 0.0 < self.alpha <= 1.0:
            raise ValueError(f"alpha must be in (0, 1], got {self.alpha}")


@dataclass(eq=False)
class ObjectTrack:
    """One 3D instance: class, map-axis-aligned box (position +- extent / 2) and evidence."""

    cls_id: int
    position: np.ndarray  # (3,) center
    extent: np.ndarray  # (3,) box size along the map axes
    observations: int = 1
    score: float = 1.0  # mean detection score
    weight: float = 0.0  # sum of the merged detections' n_points * score
    inner_points: int = 0  # depth points seen in its interior (openable) or on its top (open receptacles)
    frames: set[int] = field(default_factory=set)  # frames it was observed in
    in_view: int = 0  # frames that had it in view (detected or not; see the module's docstring)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper corners of the box."""
        return self.position - self.extent / 2.0, self.position + self.extent / 2.0

    @property
    def is_receptacle(self) -> bool:
        """Whether the track's class is a receptacle."""
        return self.cls_id in RECEPTACLE_IDS


def track_from(det: Detection, frame: int) -> ObjectTrack:
    """A new track holding one detection."""
    return ObjectTrack(
        cls_id=det.cls_id, position=np.asarray(det.position, dtype=float),
        extent=np.asarray(det.extent, dtype=float), observations=1, score=float(det.score),
        weight=max(det.n_points, 1) * float(det.score), frames={frame}, in_view=0,
    )


def merge_object(track: ObjectTrack, det: Detection, frame: int) -> None:
    """Fold a detection into an object track: means weighted by n_points * score."""
    w = max(det.n_points, 1) * float(det.score)
    k = w / (track.weight + w)
    track.position = track.position + k * (np.asarray(det.position, dtype=float) - track.position)
    track.extent = track.extent + k * (np.asarray(det.extent, dtype=float) - track.extent)
    _count(track, det.score, w, frame)


def merge_receptacle(track: ObjectTrack, lo: np.ndarray, hi: np.ndarray, score: float, weight: float,
                     frame: int) -> None:
    """Grow a receptacle track's box to the union with another box."""
    t_lo, t_hi = track.bounds()
    lo, hi = np.minimum(t_lo, lo), np.maximum(t_hi, hi)
    track.position, track.extent = (lo + hi) / 2.0, hi - lo
    _count(track, score, weight, frame)


def fuse_objects(keep: ObjectTrack, gone: ObjectTrack) -> None:
    """Fold object track `gone` into `keep`: weighted means, summed evidence."""
    k = gone.weight / max(keep.weight + gone.weight, 1e-12)
    keep.position = keep.position + k * (gone.position - keep.position)
    keep.extent = keep.extent + k * (gone.extent - keep.extent)
    n = keep.observations + gone.observations
    keep.score = (keep.score * keep.observations + gone.score * gone.observations) / n
    keep.observations = n
    keep.weight += gone.weight
    keep.frames |= gone.frames
    keep.in_view = max(keep.in_view, gone.in_view, keep.observations)


def _count(track: ObjectTrack, score: float, weight: float, frame: int) -> None:
    """Add one observation's score, weight and frame to a track."""
    track.score += (float(score) - track.score) / (track.observations + 1)
    track.observations += 1
    track.weight += weight
    track.frames.add(frame)


def box_gap(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> float:
    """Largest per-axis gap between two boxes (negative: they overlap on every axis)."""
    return float(np.max(np.maximum(a[0] - b[1], b[0] - a[1])))


def footprint_holds(obj: ObjectTrack, rec: ObjectTrack, margin: float) -> bool:
    """Whether an object's center lies over a receptacle's box footprint (with margin)."""
    lo, hi = rec.bounds()
    p = obj.position[:2]
    return bool(np.all(p >= lo[:2] - margin) and np.all(p <= hi[:2] + margin))


def inside(obj: ObjectTrack, rec: ObjectTrack, settings: SemanticMapSettings = SemanticMapSettings()) -> bool:
    """Whether an object lies within a receptacle's box: over its footprint, bottom below its top."""
    lo, hi = rec.bounds()
    bottom = obj.bounds()[0][2]
    return (footprint_holds(obj, rec, settings.xy_margin) and bottom < hi[2] - settings.top_tolerance
            and obj.position[2] > lo[2])


def on_top(obj: ObjectTrack, rec: ObjectTrack, settings: SemanticMapSettings = SemanticMapSettings()) -> bool:
    """Whether an object stands on a receptacle's top: over its footprint, bottom at its top."""
    top = rec.bounds()[1][2]
    bottom = obj.bounds()[0][2]
    return (footprint_holds(obj, rec, settings.xy_margin)
            and top - settings.top_tolerance <= bottom <= top + settings.support_gap)


def held_by(obj: ObjectTrack, rec: ObjectTrack, settings: SemanticMapSettings = SemanticMapSettings()) -> bool:
    """IQUAD's 'in': inside an openable container; inside or on top of an open receptacle (sink, table)."""
    if rec.cls_id in OPENABLE_IDS:
        return inside(obj, rec, settings)
    return inside(obj, rec, settings) or on_top(obj, rec, settings)


def count_inner(rec: ObjectTrack, points: np.ndarray, settings: SemanticMapSettings = SemanticMapSettings()) -> int:
    """How many points (N,3) lie in a receptacle's interior (openable) or just over its top (open ones)."""
    m = settings.inner_margin
    lo, hi = rec.bounds()
    if np.any(hi[:2] - lo[:2] <= 2 * m):
        return 0
    if rec.cls_id in OPENABLE_IDS:
        z_lo, z_hi = lo[2] + m, hi[2] - m
    else:
        z_lo, z_hi = hi[2] - m, hi[2] + settings.support_gap
    x = points[:, 0]
    cand = points[(x > lo[0] + m) & (x < hi[0] - m)]  # the cheap axis first: few points remain
    y, z = cand[:, 1], cand[:, 2]
    return int(np.count_nonzero((y > lo[1] + m) & (y < hi[1] - m) & (z > z_lo) & (z < z_hi)))


def evidence(track: ObjectTrack) -> float:
    """A track's support: its observations times their mean score."""
    return track.observations * track.score


def outweighed(track: ObjectTrack, tracks: Sequence[ObjectTrack], settings: SemanticMapSettings) -> bool:
    """Whether an object track of another class at the same place has more evidence (a misread object)."""
    if track.is_receptacle:
        return False
    r, e = settings.exclusive_radius, evidence(track)
    return any(u.cls_id != track.cls_id and not u.is_receptacle and evidence(u) > e
               and float(np.linalg.norm(u.position[:2] - track.position[:2])) < r for u in tracks)


def detected_often(track: ObjectTrack, settings: SemanticMapSettings) -> bool:
    """Whether a track was detected in enough of the frames that had it in view (receptacles always are)."""
    return track.is_receptacle or track.observations >= settings.min_detection_rate * track.in_view


def confirmed_tracks(tracks: Sequence[ObjectTrack], cls_id: int | None,
                     settings: SemanticMapSettings) -> list[ObjectTrack]:
    """Tracks of a class (None: all) that count: `min_observations` seen, in enough of the frames that had
    them in view, scored `min_track_score` on average, not outweighed at their place."""
    return [t for t in tracks if (cls_id is None or t.cls_id == cls_id) and t.observations >= settings.min_observations
            and t.score >= settings.min_track_score and detected_often(t, settings)
            and not outweighed(t, tracks, settings)]


@dataclass(frozen=True)
class CameraView:
    """What a frame's camera saw: its depth image (m, 0 or NaN where none), intrinsics and pose in the map."""

    depth: np.ndarray
    K: np.ndarray
    T_map_optical: np.ndarray


def in_view(view: CameraView, positions: np.ndarray, sizes: np.ndarray, settings: SemanticMapSettings) -> np.ndarray:
    """(N,) bool: which 3D points (with their sizes) a frame had in view, unoccluded (module docstring)."""
    positions = np.asarray(positions, dtype=float).reshape(-1, 3)
    if len(positions) == 0:
        return np.zeros(0, dtype=bool)
    T = np.linalg.inv(view.T_map_optical)
    p = positions @ T[:3, :3].T + T[:3, 3]
    z = p[:, 2]
    h, w = view.depth.shape
    fx, fy, cx, cy = view.K[0, 0], view.K[1, 1], view.K[0, 2], view.K[1, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = fx * p[:, 0] / z + cx
        v = fy * p[:, 1] / z + cy
        span = fx * np.asarray(sizes, dtype=float) / z
    linear = math.sqrt(pixel_scale((h, w)))  # the pixel settings are set for a 160x120 frame
    m = settings.view_margin_px * linear
    ok = (z > 0.05) & (u >= m) & (u < w - m) & (v >= m) & (v < h - m) & (span >= settings.view_min_pixels * linear)
    out = np.zeros(len(positions), dtype=bool)
    for i in np.flatnonzero(ok):
        d = view.depth[int(round(v[i])), int(round(u[i]))]
        if np.isfinite(d) and d > 0.0:
            out[i] = d >= z[i] - settings.view_depth_tolerance - sizes[i] / 2.0
    return out


def contained_in(objects: Sequence[ObjectTrack], receptacles: Sequence[ObjectTrack],
                 settings: SemanticMapSettings = SemanticMapSettings()) -> bool | None:
    """Whether one of the objects lies in one of the receptacles; None if none was seen or looked into."""
    if not receptacles:
        return None
    if any(held_by(o, r, settings) for o in objects for r in receptacles):
        return True
    if all(r.inner_points < settings.min_inner_points for r in receptacles):
        return None
    return False


def footprint_overlap(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray],
                      pad: float = 0.02) -> float:
    """Shared xy area of two boxes (each padded by `pad`) over the smaller one's; 0 if their heights miss."""
    lo_a, hi_a = a[0] - pad, a[1] + pad
    lo_b, hi_b = b[0] - pad, b[1] + pad
    side = np.clip(np.minimum(hi_a, hi_b) - np.maximum(lo_a, lo_b), 0.0, None)
    if side[2] <= 0.0:
        return 0.0
    smaller = min(np.prod(hi_a[:2] - lo_a[:2]), np.prod(hi_b[:2] - lo_b[:2]))
    return float(side[0] * side[1] / smaller)


def greedy_pairs(dist: np.ndarray, limit: float) -> list[tuple[int, int]]:
    """One-to-one (row, col) pairs by ascending distance, each finite and at most `limit`."""
    pairs: list[tuple[int, int]] = []
    if dist.size == 0:
        return pairs
    used_r: set[int] = set()
    used_c: set[int] = set()
    for flat in np.argsort(dist, axis=None):
        r, c = divmod(int(flat), dist.shape[1])
        if not np.isfinite(dist[r, c]) or dist[r, c] > limit:
            break
        if r not in used_r and c not in used_c:
            pairs.append((r, c))
            used_r.add(r)
            used_c.add(c)
    return pairs


@dataclass
class SemanticMap:
    """Per-cell class probabilities, coverage and 3D tracks of the current task."""

    spec: GridSpec
    num_classes: int
    settings: SemanticMapSettings = field(default_factory=SemanticMapSettings)

    def __post_init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Empty map: zero probabilities, nothing covered, no tracks."""
        self.probs = np.zeros((*self.spec.shape, self.num_classes), dtype=np.float32)
        self.coverage = np.zeros(self.spec.shape, dtype=bool)
        self._tracks: list[ObjectTrack] = []
        self.frame_count = 0

    def init_from(self, memorial_probs: np.ndarray) -> None:
        """Start a task from a memorial map (the thesis's mode): its probabilities, no coverage or tracks."""
        m = np.asarray(memorial_probs, dtype=np.float32)
        if m.shape != self.probs.shape:
            raise ValueError(f"memorial map of shape {m.shape}, expected {self.probs.shape}")
        self.reset()
        self.probs[:] = np.clip(np.nan_to_num(m), 0.0, 1.0)

    def snapshot(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of (probs, coverage) for the memorial store."""
        return self.probs.copy(), self.coverage.copy()

    # ------------------------------------------------------------------ update

    def update(self, detections: Sequence[Detection], depth_points_map: np.ndarray,
               view: CameraView | None = None) -> np.ndarray:
        """Integrate one frame (with its camera view: which tracks it had in view); returns its footprint."""
        for d in detections:
            if not 0 < d.cls_id < self.num_classes:
                raise ValueError(f"detection class id {d.cls_id} outside 1..{self.num_classes - 1}")
        points = np.asarray(depth_points_map, dtype=np.float64).reshape(-1, 3)
        seen = self.seen_cells(points)
        scores = np.zeros_like(self.probs)
        told = np.repeat(seen[..., None], self.num_classes, axis=2)  # (cell, class) pairs this frame informs
        for t in self._out_of_view(view):  # a frame that could not see an object says nothing of its class there
            rows, cols = self.footprint_cells(t.bounds())
            told[rows, cols, t.cls_id] = False
        for d in detections:
            rows, cols = self.footprint_cells(d.bounds())
            seen[rows, cols] = True
            told[rows, cols, d.cls_id] = True
            cell = scores[rows, cols, d.cls_id]
            scores[rows, cols, d.cls_id] = np.maximum(cell, d.score)
        a = np.float32(self.settings.alpha)
        self.probs[told] = (1 - a) * self.probs[told] + a * scores[told]
        self.coverage |= seen
        self._update_tracks([d for d in detections if d.score >= self.settings.min_score])
        self._count_in_view(view)
        self._count_inner(points)
        self.frame_count += 1
        return seen

    def _objects_in_view(self, view: CameraView | None) -> tuple[list[ObjectTrack], np.ndarray]:
        """The object tracks and which of them a frame had in view (none without a view)."""
        objects = [t for t in self._tracks if not t.is_receptacle]
        if view is None or not objects:
            return objects, np.zeros(len(objects), dtype=bool)
        sizes = np.array([max(float(np.max(t.extent)), 0.03) for t in objects])
        return objects, in_view(view, np.array([t.position for t in objects]), sizes, self.settings)

    def _out_of_view(self, view: CameraView | None) -> list[ObjectTrack]:
        """The object tracks a frame did not have in view (all of them without a view)."""
        objects, shown = self._objects_in_view(view)
        return [t for t, s in zip(objects, shown, strict=True) if not s]

    def _count_in_view(self, view: CameraView | None) -> None:
        """Count this frame for the object tracks it detected or had in view."""
        objects, shown = self._objects_in_view(view)
        frame = self.frame_count
        for t, s in zip(objects, shown, strict=True):
            t.in_view += bool(s or frame in t.frames)

    def seen_cells(self, points: np.ndarray) -> np.ndarray:
        """(H,W) bool: cells holding at least `min_points_seen` of the points."""
        rows, cols, ok = self.spec.cells_of(points[:, :2])
        flat = rows[ok] * self.spec.width + cols[ok]
        n = np.bincount(flat, minlength=self.spec.width * self.spec.height)
        return (n >= self.settings.min_points_seen).reshape(self.spec.shape)

    def footprint_cells(self, bounds: tuple[np.ndarray, np.ndarray]) -> tuple[slice, slice]:
        """Row and column slices of the cells under a 3D box's footprint (empty if off the grid)."""
        lo, hi = bounds
        r0, c0 = self.spec.cell_of(lo[0], lo[1])
        r1, c1 = self.spec.cell_of(hi[0], hi[1])
        s = self.spec
        off = (hi[0] < s.origin_x or lo[0] >= s.origin_x + s.width * s.resolution
               or hi[1] < s.origin_y or lo[1] >= s.origin_y + s.height * s.resolution)
        if off:
            return slice(0, 0), slice(0, 0)
        return slice(r0, r1 + 1), slice(c0, c1 + 1)

    def _update_tracks(self, detections: list[Detection]) -> None:
        """Merge a frame's detections into the tracks, class by class."""
        for cls_id in sorted({d.cls_id for d in detections}):
            dets = [d for d in detections if d.cls_id == cls_id]
            if cls_id in RECEPTACLE_IDS:
                self._merge_receptacles(dets)
            else:
                self._merge_objects(cls_id, dets)

    def _merge_objects(self, cls_id: int, dets: list[Detection]) -> None:
        """Assign one frame's detections of an object class one-to-one to tracks; open tracks for the rest."""
        tracks = [t for t in self._tracks if t.cls_id == cls_id]
        pos_d = np.array([d.position for d in dets], dtype=float).reshape(-1, 3)
        pos_t = np.array([t.position for t in tracks], dtype=float).reshape(-1, 3)
        dist = np.linalg.norm(pos_d[:, None, :] - pos_t[None, :, :], axis=-1)
        s = self.settings
        for i, d in enumerate(dets):
            for j, t in enumerate(tracks):
                far = dist[i, j] > s.object_merge_radius
                if far and footprint_overlap(d.bounds(), t.bounds()) < s.object_merge_overlap:
                    dist[i, j] = np.inf
        matched = set()
        for i, j in greedy_pairs(dist, np.inf):
            merge_object(tracks[j], dets[i], self.frame_count)
            matched.add(i)
        self._tracks += [track_from(d, self.frame_count) for i, d in enumerate(dets) if i not in matched]
        self._fuse_objects(cls_id)

    def _same_object(self, a: ObjectTrack, b: ObjectTrack) -> bool:
        """Whether two tracks of one class are one object: never seen together, and close or overlapping."""
        if a.frames & b.frames:
            return False
        s = self.settings
        return (float(np.linalg.norm(a.position - b.position)) <= s.object_merge_radius
                or footprint_overlap(a.bounds(), b.bounds()) >= s.object_merge_overlap)

    def _fuse_objects(self, cls_id: int) -> None:
        """Fuse tracks of one class that drifted together (a first partial view can open a second track)."""
        while True:
            tracks = [t for t in self._tracks if t.cls_id == cls_id]
            pair = next(((a, b) for i, a in enumerate(tracks) for b in tracks[i + 1:] if self._same_object(a, b)),
                        None)
            if pair is None:
                return
            keep, gone = pair
            fuse_objects(keep, gone)
            self._tracks.remove(gone)

    def _merge_receptacles(self, dets: list[Detection]) -> None:
        """Add receptacle detections as boxes, joined with the tracks they touch."""
        for d in dets:
            new = track_from(d, self.frame_count)
            self._tracks.append(new)
            self._fuse_receptacle(new)

    def _fuse_receptacle(self, track: ObjectTrack) -> None:
        """Fold every same-class receptacle track within the merge gap of `track` into the oldest of them."""
        while True:
            box = track.bounds()
            other = next((t for t in self._tracks if t is not track and t.cls_id == track.cls_id
                          and box_gap(t.bounds(), box) <= self.settings.receptacle_merge_gap), None)
            if other is None:
                return
            lo, hi = box
            observations = track.observations
            merge_receptacle(other, lo, hi, track.score, track.weight, self.frame_count)
            other.observations += observations - 1
            other.inner_points += track.inner_points
            other.frames |= track.frames
            self._tracks.remove(track)
            track = other

    def _count_inner(self, points: np.ndarray) -> None:
        """Credit each receptacle track with the frame's depth points in its interior or on its top."""
        if points.size == 0:
            return
        for t in self._tracks:
            if t.is_receptacle:
                t.inner_points += count_inner(t, points, self.settings)

    # ------------------------------------------------------------------ queries

    def tracks(self, cls_id: int | None = None, confirmed: bool = True) -> list[ObjectTrack]:
        """Tracks of a class (None: all); only those that count (`confirmed_tracks`) unless `confirmed` is False."""
        if not confirmed:
            return [t for t in self._tracks if cls_id is None or t.cls_id == cls_id]
        return confirmed_tracks(self._tracks, cls_id, self.settings)

    def count(self, cls_id: int) -> int:
        """Number of distinct confirmed 3D instances of a class seen this task."""
        return len(self.tracks(cls_id))

    def contained_in(self, obj_cls: int, container_cls: int) -> bool | None:
        """Whether a confirmed object of `obj_cls` lies in a receptacle of `container_cls`.

        None when the evidence cannot tell: no receptacle of the class was seen, or none was looked
        into (`min_inner_points` depth points in its interior, or on its top for open receptacles).
        """
        return contained_in(self.tracks(obj_cls), self.tracks(container_cls, confirmed=False), self.settings)

    def best_cells(self, cls_id: int, k: int | None = None, min_prob: float = 0.0) -> list[tuple[int, int, float]]:
        """(row, col, probability) of the cells most likely to hold a class, best first, above `min_prob`."""
        p = self.probs[..., cls_id]
        rows, cols = np.nonzero(p > min_prob)
        order = np.lexsort((cols, rows, -p[rows, cols]))
        if k is not None:
            order = order[:k]
        return [(int(rows[i]), int(cols[i]), float(p[rows[i], cols[i]])) for i in order]
