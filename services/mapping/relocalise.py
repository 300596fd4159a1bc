"""Where the robot is when nobody knows: the first scans of a task registered to the layout from every pose.

A task starts from a pose someone gives (the dock, by the planner) and odometry starts there. A mapping that
restarted while the robot was away, or a robot that did not get back to its dock, starts wrong: the scans do not
lie on the layout where the hint puts them. Then the cloud is scored from a grid of poses over the room (a
distance field of the outline makes each score a lookup), the best few are refined by Gauss-Newton with a wide
and then the usual pairing distance, and the best is taken if it fits and no other pose fits about as well (a
symmetric room stays unresolved rather than guessed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from services.mapping.localise import LayoutLocaliser, se2

CHUNK = 32  # candidate positions scored at once (a few MB of probes)


class RelocalisationSettings(BaseModel):
    """When the hint is doubted, and how the room is searched."""

    model_config = ConfigDict(extra="forbid")
    enabled: bool = True
    hint_inliers: float = Field(0.5, ge=0, le=1, description="the hint stands while at least this share of the "
                                "scan lies within `inlier_distance` of the layout where it puts it")
    inlier_distance: float = Field(0.1, gt=0, description="a point this close to an outline fits the hint (m)")
    score_distance: float = Field(0.03, gt=0, description="...and a pose found by the search: closer, so that "
                                  "of two poses a few cm apart the right one fits better (m)")
    spacing: float = Field(0.25, gt=0, description="grid of candidate positions (m)")
    headings: int = Field(72, ge=4, le=720, description="candidate headings per position")
    probe_points: int = Field(64, ge=8, description="points of the cloud each candidate is scored with")
    refine: int = Field(16, ge=1, description="best candidates refined by Gauss-Newton")
    coarse_distance: float = Field(0.4, gt=0, description="pairing distance of the first refinement (m)")
    min_inliers: float = Field(0.6, ge=0, le=1, description="share of the scan that must fit the pose found "
                                "(within `score_distance`)")
    ambiguity: float = Field(0.1, ge=0, le=1, description="a second pose farther than `distinct` whose fit is "
                             "within this share of the best one's leaves the pose unresolved")
    distinct: float = Field(0.5, gt=0, description="poses this far apart (m, or rad of heading) are different")


@dataclass(frozen=True)
class Relocalisation:
    """A pose found for the cloud, how well it fits, and the best different pose's fit."""

    pose: tuple[float, float, float]
    inliers: float
    runner_up: float


class Relocaliser:
    """Finds the base's planar pose from one cloud (base frame) against a layout's outline."""

    def __init__(self, localiser: LayoutLocaliser, settings: RelocalisationSettings) -> None:
        self.localiser = localiser
        self.settings = settings
        pts = localiser.outline.points
        self.lo, self.hi = pts.min(axis=0), pts.max(axis=0)
        self.cell = 0.02
        self._field: np.ndarray | None = None  # distance to the outline on a grid, made on first use

    def fits(self, cloud: np.ndarray, pose: tuple[float, float, float], distance: float) -> float:
        """Share of the (N, 2) base-frame cloud within `distance` of the outline with the base at pose."""
        if not len(cloud):
            return 0.0
        dist, _ = self.localiser.tree.query(_placed(cloud, pose), distance_upper_bound=distance)
        return float(np.isfinite(dist).mean())

    def doubts(self, cloud: np.ndarray, hint: tuple[float, float, float]) -> bool:
        """Whether the scan does not fit where the hint puts the base."""
        return self.fits(cloud, hint, self.settings.inlier_distance) < self.settings.hint_inliers

    def search(self, cloud: np.ndarray) -> Relocalisation | None:
        """The pose of the base that fits the cloud best, if it fits and is unambiguous; else None."""
        s = self.settings
        if len(cloud) < self.localiser.settings.min_points:
            return None
        refined = [r for r in (self._refine(cloud, c) for c in self._candidates(cloud)) if r is not None]
        if not refined:
            return None
        scored = sorted(((self.fits(cloud, pose, s.score_distance), pose) for pose in refined), reverse=True)
        best_fit, best = self._polish(cloud, *scored[0])
        runner_up = max((f for f, pose in scored[1:] if _apart(pose, best, s.distinct)), default=0.0)
        if best_fit < s.min_inliers or runner_up > best_fit - s.ambiguity:
            return None
        return Relocalisation(best, best_fit, runner_up)

    def _polish(self, cloud: np.ndarray, fit: float, pose: tuple[float, float, float]
                ) -> tuple[float, tuple[float, float, float]]:
        """The best of a pose and its neighbours a pairing distance away, each refined finely: parallel edges
        that far apart (a wall and a plinth) hold Gauss-Newton in the wrong one's well."""
        step = self.localiser.settings.max_distance
        for dx, dy in ((step, 0.0), (-step, 0.0), (0.0, step), (0.0, -step)):
            start = (pose[0] + dx, pose[1] + dy, pose[2])
            fix = self.localiser.solve(_placed(cloud, start), step, iterations=20)
            if fix is None:
                continue
            moved = _corrected(fix.T, start)
            if (f := self.fits(cloud, moved, self.settings.score_distance)) > fit:
                fit, pose = f, moved
        return fit, pose

    def _distance_field(self) -> np.ndarray:
        if self._field is None:
            nx, ny = (np.ceil((self.hi - self.lo) / self.cell).astype(int) + 1)
            xs, ys = self.lo[0] + self.cell * np.arange(nx), self.lo[1] + self.cell * np.arange(ny)
            grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
            dist, _ = self.localiser.tree.query(grid)
            self._field = dist.reshape(nx, ny)
        return self._field

    def _candidates(self, cloud: np.ndarray) -> list[tuple[float, float, float]]:
        """The `refine` best grid poses by a robust score from the distance field."""
        s = self.settings
        field = self._distance_field()
        probe = cloud[:: max(1, len(cloud) // s.probe_points)][: s.probe_points]
        xs = np.arange(self.lo[0] + s.spacing / 2, self.hi[0], s.spacing)
        ys = np.arange(self.lo[1] + s.spacing / 2, self.hi[1], s.spacing)
        yaws = np.arange(s.headings) * (2 * math.pi / s.headings)
        c, sn = np.cos(yaws), np.sin(yaws)
        rotated = np.stack([probe[:, 0] * c[:, None] - probe[:, 1] * sn[:, None],
                            probe[:, 0] * sn[:, None] + probe[:, 1] * c[:, None]], axis=-1)  # (H, P, 2)
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        origins = np.stack([gx.ravel(), gy.ravel()], axis=-1)  # (G, 2)
        score = np.concatenate([self._scores(field, origins[i:i + CHUNK], rotated)
                                for i in range(0, len(origins), CHUNK)])  # (G, H): lower is better
        order = np.argsort(score, axis=None)
        chosen: list[tuple[float, float, float]] = []
        for flat in order:
            g, h = np.unravel_index(flat, score.shape)
            pose = (float(origins[g, 0]), float(origins[g, 1]), float(yaws[h]))
            if all(_apart(pose, other, s.distinct) for other in chosen):
                chosen.append(pose)
            if len(chosen) == s.refine:
                break
        return chosen

    def _scores(self, field: np.ndarray, origins: np.ndarray, rotated: np.ndarray) -> np.ndarray:
        """Mean clipped distance to the outline of the rotated probes placed at each origin: (G, H)."""
        ij = np.rint((origins[:, None, None, :] + rotated[None] - self.lo) / self.cell).astype(np.int32)
        inside = (ij >= 0).all(-1) & (ij[..., 0] < field.shape[0]) & (ij[..., 1] < field.shape[1])
        d = np.where(inside, field[np.clip(ij[..., 0], 0, field.shape[0] - 1),
                                   np.clip(ij[..., 1], 0, field.shape[1] - 1)], np.inf)
        return np.minimum(d, self.settings.coarse_distance).mean(axis=-1)

    def _refine(self, cloud: np.ndarray, pose: tuple[float, float, float]) -> tuple[float, float, float] | None:
        """Gauss-Newton from a candidate, first pairing widely then as the localiser does."""
        fine = self.localiser.settings.max_distance
        coarse, fine = self.settings.coarse_distance, self.localiser.settings.max_distance
        # weights as wide as the pairing, the last pass the localiser's own
        for distance, scale in ((coarse, coarse / 4), ((coarse + fine) / 2, (coarse + fine) / 8), (fine, fine / 4),
                                (fine, self.localiser.settings.robust_scale)):
            fix = self.localiser.solve(_placed(cloud, pose), distance, iterations=20, robust_scale=scale)
            if fix is None:
                return None
            pose = _corrected(fix.T, pose)
        return pose


def _corrected(T_fix: np.ndarray, pose: tuple[float, float, float]) -> tuple[float, float, float]:
    """The base pose after a registration's correction (in the map) of the cloud placed at `pose`."""
    T = T_fix @ se2(*pose)
    return float(T[0, 2]), float(T[1, 2]), math.atan2(T[1, 0], T[0, 0])


def _placed(cloud: np.ndarray, pose: tuple[float, float, float]) -> np.ndarray:
    """The base-frame (N, 2) cloud in the map with the base at pose."""
    T = se2(*pose)
    return cloud[:, :2] @ T[:2, :2].T + T[:2, 2]


def _apart(a: tuple[float, float, float], b: tuple[float, float, float], distinct: float) -> bool:
    turn = abs((a[2] - b[2] + math.pi) % (2 * math.pi) - math.pi)
    return math.hypot(a[0] - b[0], a[1] - b[1]) > distinct or turn > distinct
