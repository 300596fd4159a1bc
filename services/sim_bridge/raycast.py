"""Batch ray casting over primitive solids: one triangle mesh, intersected by Embree (trimesh + embreex)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np
import trimesh
from trimesh.ray.ray_pyembree import RayMeshIntersector

from world.geometry import Solid

SPHERE_SUBDIVISIONS = 3
CYLINDER_SECTIONS = 32
_MIN_DENOM = 1e-12
CONE_MARGIN = 1e-9  # slack of the bounding-cone test, so that rounding never drops a ray the slab test keeps


@dataclass(frozen=True)
class RayHits:
    """First hits of a batch of rays; misses have distance inf, index -1, zero normal and NaN point."""

    distance: np.ndarray  # (N,) float64, along the unit direction
    index: np.ndarray  # (N,) int64, solid index or -1
    normal: np.ndarray  # (N,3) float64, unit, facing against the ray
    origins: np.ndarray  # (N,3) float64 (a shared origin may be a broadcast view)
    directions: np.ndarray  # (N,3) float64, unit

    @property
    def hit(self) -> np.ndarray:
        """Boolean mask of the rays that hit a solid."""
        return self.index >= 0

    @property
    def point(self) -> np.ndarray:
        """(N,3) float64 first-hit points, NaN for misses (computed when asked: the sensors need none)."""
        hit = self.hit
        point = self.origins + np.where(hit, self.distance, 0.0)[:, None] * self.directions
        point[~hit] = np.nan
        return point


def _radial_scale(min_plane_distance: float) -> float:
    """Scale that puts a unit faceted surface midway between its inscribed and circumscribed radius."""
    return 2.0 / (1.0 + min_plane_distance)


@cache
def unit_mesh(kind: str) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of the unit primitive of a kind (box of side 1, unit radius, unit height)."""
    if kind == "box":
        mesh = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
    elif kind == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=SPHERE_SUBDIVISIONS, radius=1.0)
        dmin = float(np.min(np.einsum("ij,ij->i", mesh.face_normals, mesh.triangles[:, 0])))
        vertices = np.asarray(mesh.vertices, dtype=np.float64) * _radial_scale(dmin)
    elif kind == "cylinder":
        mesh = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=CYLINDER_SECTIONS)
        vertices = np.asarray(mesh.vertices, dtype=np.float64).copy()
        vertices[:, :2] *= _radial_scale(float(np.cos(np.pi / CYLINDER_SECTIONS)))
    else:
        raise ValueError(f"unknown solid kind {kind!r}; known: box, sphere, cylinder")
    faces = np.asarray(mesh.faces, dtype=np.int64)
    vertices.flags.writeable = False
    faces.flags.writeable = False
    return vertices, faces


def solid_scale(solid: Solid) -> np.ndarray:
    """Per-axis scale that maps the unit primitive of the solid's kind onto the solid."""
    sx, sy, sz = solid.size
    if solid.kind == "box":
        return np.array([sx, sy, sz], dtype=np.float64)
    if solid.kind == "sphere":
        return np.array([sx, sx, sx], dtype=np.float64)
    return np.array([sx, sx, sz], dtype=np.float64)


def solid_triangles(solid: Solid) -> tuple[np.ndarray, np.ndarray]:
    """World-frame vertices and faces of one solid's triangle mesh."""
    vertices, faces = unit_mesh(solid.kind)
    pose = np.asarray(solid.pose, dtype=np.float64)
    world = (vertices * solid_scale(solid)) @ pose[:3, :3].T + pose[:3, 3]
    return world, faces


def _same_shape(a: Solid, b: Solid) -> bool:
    """Whether two solids have the same kind and size."""
    return a.kind == b.kind and tuple(a.size) == tuple(b.size)


def _broadcast_rays(origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Origins and directions as (N,3) float64 arrays, broadcasting a single origin."""
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    o = np.asarray(origins, dtype=np.float64)
    o = np.broadcast_to(o.reshape(-1, 3), d.shape) if o.size == 3 else o.reshape(-1, 3)
    if o.shape != d.shape:
        raise ValueError(f"origins {o.shape} and directions {d.shape} do not match")
    return o, d


class _Layer:
    """The triangle mesh of some of the solids with its Embree scene, per-triangle planes and owners."""

    def __init__(self, solids: Sequence[Solid], owners: Sequence[int]) -> None:
        verts, faces, owner = [], [], []
        offset = 0
        for i, solid in zip(owners, solids, strict=True):
            v, f = solid_triangles(solid)
            verts.append(v)
            faces.append(f + offset)
            owner.append(np.full(len(f), i, dtype=np.int64))
            offset += len(v)
        self.tri_solid = np.concatenate(owner) if owner else np.zeros(0, dtype=np.int64)
        self.intersector: RayMeshIntersector | None = None
        if offset:
            vertices, triangles = np.concatenate(verts), np.concatenate(faces)
            corners = vertices[triangles]
            n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
            n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
            self.tri_normal, self.tri_offset = n, np.einsum("ij,ij->i", n, corners[:, 0])
            self.lower, self.upper = vertices.min(axis=0) - 1e-6, vertices.max(axis=0) + 1e-6
            mesh = trimesh.Trimesh(vertices=vertices, faces=triangles, process=False, validate=False)
            self.intersector = RayMeshIntersector(mesh)
            self.intersector.intersects_first(np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]))

    def cast(self, o: np.ndarray, d: np.ndarray, max_range: float) -> RayHits:
        """First hits with exact float64 distances on the triangles Embree reported, cut at max_range."""
        if self.intersector is None:
            return _misses(o, d)
        tri = self.intersector.intersects_first(o, d)
        hit = tri >= 0
        safe = np.where(hit, tri, 0)
        normal = self.tri_normal[safe]
        denom = np.einsum("ij,ij->i", normal, d)
        denom[np.abs(denom) < _MIN_DENOM] = _MIN_DENOM
        if o.strides[0] == 0:  # one shared origin: plane offsets relative to it, per triangle
            t = (self.tri_offset - self.tri_normal @ o[0])[safe] / denom
        else:
            t = (self.tri_offset[safe] - np.einsum("ij,ij->i", normal, o)) / denom
        np.maximum(t, 0.0, out=t)
        hit &= t <= max_range
        miss = ~hit
        t[miss] = np.inf
        normal *= np.where(denom > 0.0, -1.0, 1.0)[:, None]
        normal[miss] = 0.0
        return RayHits(distance=t, index=np.where(hit, self.tri_solid[safe], -1), normal=normal, origins=o,
                       directions=d)


class BatchRaycaster:
    """First-hit ray caster over a list of solids, using Embree through trimesh.

    Solids that have moved since the caster was made (doors) live in a small second mesh of their own,
    so that moving them rebuilds only that one and not the whole room."""

    def __init__(self, solids: Sequence[Solid]) -> None:
        """Build the triangle mesh and its Embree scene for the solids."""
        self.build_count = 0
        self.static_build_count = 0  # builds of the mesh of the solids that never moved (the big one)
        self._moved: frozenset[int] = frozenset()
        self._build(solids, rebuild_static=True)

    @property
    def solids(self) -> tuple[Solid, ...]:
        """The solids the current meshes were built from, in index order."""
        return self._solids

    @property
    def backend(self) -> str:
        """Module of the intersector in use ('trimesh.ray.ray_pyembree' for Embree; 'none' if empty)."""
        layer = next((la for la in self._layers if la.intersector is not None), None)
        return "none" if layer is None else type(layer.intersector).__module__

    @property
    def num_triangles(self) -> int:
        """Number of triangles of the meshes."""
        return sum(len(la.tri_solid) for la in self._layers)

    def _build(self, solids: Sequence[Solid], rebuild_static: bool) -> None:
        """Build the moving solids' mesh, and the other solids' one too if asked."""
        self._solids = tuple(solids)
        self._poses = [np.array(s.pose, dtype=np.float64) for s in self._solids]
        moving = sorted(self._moved)
        if rebuild_static:
            still = [i for i in range(len(self._solids)) if i not in self._moved]
            self._static = _Layer([self._solids[i] for i in still], still)
            self.static_build_count += 1
        self._moving = _Layer([self._solids[i] for i in moving], moving)
        self._layers = (self._static, self._moving) if moving else (self._static,)
        self.build_count += 1

    def _changed(self, solids: Sequence[Solid]) -> set[int] | None:
        """Indices of the solids whose pose differs from the built ones (None: number or shapes differ)."""
        if len(solids) != len(self._solids):
            return None
        changed = set()
        for i, (new, old, pose) in enumerate(zip(solids, self._solids, self._poses, strict=True)):
            if not _same_shape(new, old):
                return None
            if not np.array_equal(np.asarray(new.pose), pose):
                changed.add(i)
        return changed

    def needs_rebuild(self, solids: Sequence[Solid]) -> bool:
        """Whether the solids differ from the built ones in number, shape or pose."""
        return self._changed(solids) != set()

    def update(self, solids: Sequence[Solid]) -> bool:
        """Rebuild the meshes of the solids that moved or changed; return whether any was rebuilt."""
        changed = self._changed(solids)
        if changed == set():
            self._solids = tuple(solids)
            return False
        if changed is None:
            self._moved = frozenset()
            self._build(solids, rebuild_static=True)
        else:
            new = not changed <= self._moved
            self._moved = self._moved | changed
            self._build(solids, rebuild_static=new)
        return True

    def cast(self, origins: np.ndarray, directions: np.ndarray, max_range: float = np.inf) -> RayHits:
        """Cast rays (unit directions; one origin may be shared) and return their first hits."""
        o, d = _broadcast_rays(origins, directions)
        if len(d) == 0:
            return _misses(o, d)
        hits = self._static.cast(o, d, max_range)
        if len(self._layers) == 1:
            return hits
        reach = np.minimum(hits.distance, max_range)
        if o.strides[0] == 0:  # one shared origin: only the rays in the box's bounding cone can meet it
            near = _meets_box_from(o[0], d, self._moving.lower, self._moving.upper, reach)
        else:
            near = _meets_box(o, d, self._moving.lower, self._moving.upper, reach)
        if not near.any():
            return hits
        idx = np.flatnonzero(near)
        return _nearest_at(hits, idx, self._moving.cast(o[idx], d[idx], max_range))


def _meets_box(o: np.ndarray, d: np.ndarray, lower: np.ndarray, upper: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """Which rays enter an axis-aligned box before `reach` (slab test)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t0, t1 = (lower - o) * inv, (upper - o) * inv
    t0, t1 = np.nan_to_num(t0, nan=-np.inf), np.nan_to_num(t1, nan=np.inf)
    enter = np.minimum(t0, t1).max(axis=1)
    leave = np.maximum(t0, t1).min(axis=1)
    return (leave >= np.maximum(enter, 0.0)) & (enter <= reach)


def _meets_box_from(origin: np.ndarray, d: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                    reach: np.ndarray) -> np.ndarray:
    """_meets_box for rays from one origin: the slab test only for the rays aimed within the box's bounding
    sphere (unit directions; the same answers, a dot product per ray instead of the slab test's arithmetic)."""
    centre, radius = (lower + upper) / 2.0, float(np.linalg.norm(upper - lower)) / 2.0
    to_centre = centre - origin
    dist = float(np.linalg.norm(to_centre))
    if dist <= radius * (1.0 + CONE_MARGIN):
        return _meets_box(np.broadcast_to(origin, d.shape), d, lower, upper, reach)
    cos_cone = np.sqrt(dist * dist - radius * radius) / dist
    aimed = (d @ (to_centre / dist) >= cos_cone - CONE_MARGIN) & (reach >= dist - radius * (1.0 + CONE_MARGIN))
    out = np.zeros(len(d), dtype=bool)
    idx = np.flatnonzero(aimed)
    if len(idx):
        out[idx] = _meets_box(np.broadcast_to(origin, (len(idx), 3)), d[idx], lower, upper, reach[idx])
    return out


def _nearest_at(hits: RayHits, idx: np.ndarray, other: RayHits) -> RayHits:
    """`hits` with the rays at idx replaced by `other`'s where those are nearer."""
    wins = other.distance < hits.distance[idx]
    at = idx[wins]
    distance, index, normal = hits.distance.copy(), hits.index.copy(), hits.normal.copy()
    distance[at], index[at], normal[at] = other.distance[wins], other.index[wins], other.normal[wins]
    return RayHits(distance=distance, index=index, normal=normal, origins=hits.origins, directions=hits.directions)


def _misses(o: np.ndarray, d: np.ndarray) -> RayHits:
    """A RayHits of rays that all miss."""
    n = len(d)
    return RayHits(distance=np.full(n, np.inf), index=np.full(n, -1, dtype=np.int64), normal=np.zeros((n, 3)),
                   origins=o, directions=d)
