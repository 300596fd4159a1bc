"""Batch ray casting over primitive solids: one triangle mesh, intersected by Embree (trimesh + embreex)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np
import trimesh
from trimesh.ray.ray_pyembree import RayMeshIntersector

from services.sim_bridge.geometry import Solid

SPHERE_SUBDIVISIONS = 3
CYLINDER_SECTIONS = 32
_MIN_DENOM = 1e-12


@dataclass(frozen=True)
class RayHits:
    """First hits of a batch of rays; misses have distance inf, index -1, zero normal and NaN point."""

    distance: np.ndarray  # (N,) float64, along the unit direction
    index: np.ndarray  # (N,) int64, solid index or -1
    normal: np.ndarray  # (N,3) float64, unit, facing against the ray
    point: np.ndarray  # (N,3) float64

    @property
    def hit(self) -> np.ndarray:
        """Boolean mask of the rays that hit a solid."""
        return self.index >= 0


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


class BatchRaycaster:
    """First-hit ray caster over a list of solids, using Embree through trimesh."""

    def __init__(self, solids: Sequence[Solid]) -> None:
        """Build the triangle mesh and its Embree scene for the solids."""
        self.build_count = 0
        self._build(solids)

    @property
    def solids(self) -> tuple[Solid, ...]:
        """The solids the current mesh was built from, in index order."""
        return self._solids

    @property
    def backend(self) -> str:
        """Module of the intersector in use ('trimesh.ray.ray_pyembree' for Embree; 'none' if empty)."""
        return "none" if self._intersector is None else type(self._intersector).__module__

    @property
    def num_triangles(self) -> int:
        """Number of triangles of the combined mesh."""
        return len(self._tri_solid)

    def _build(self, solids: Sequence[Solid]) -> None:
        """Concatenate the solids' meshes, keep per-triangle planes and solid indices, build Embree."""
        self._solids = tuple(solids)
        self._poses = [np.array(s.pose, dtype=np.float64) for s in self._solids]
        verts, faces, owner = [], [], []
        offset = 0
        for i, solid in enumerate(self._solids):
            v, f = solid_triangles(solid)
            verts.append(v)
            faces.append(f + offset)
            owner.append(np.full(len(f), i, dtype=np.int64))
            offset += len(v)
        self._tri_solid = np.concatenate(owner) if owner else np.zeros(0, dtype=np.int64)
        self._intersector: RayMeshIntersector | None = None
        if offset:
            vertices, triangles = np.concatenate(verts), np.concatenate(faces)
            self._set_planes(vertices[triangles])
            mesh = trimesh.Trimesh(vertices=vertices, faces=triangles, process=False, validate=False)
            self._intersector = RayMeshIntersector(mesh)
            self._intersector.intersects_first(np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]))
        self.build_count += 1

    def _set_planes(self, triangles: np.ndarray) -> None:
        """Store unit normals and plane offsets of the (F,3,3) world triangles."""
        n = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
        self._tri_normal = n
        self._tri_offset = np.einsum("ij,ij->i", n, triangles[:, 0])

    def needs_rebuild(self, solids: Sequence[Solid]) -> bool:
        """Whether the solids differ from the built ones in number, shape or pose."""
        if len(solids) != len(self._solids):
            return True
        for new, old, pose in zip(solids, self._solids, self._poses, strict=True):
            if not _same_shape(new, old) or not np.array_equal(np.asarray(new.pose), pose):
                return True
        return False

    def update(self, solids: Sequence[Solid]) -> bool:
        """Rebuild the mesh if any solid moved or changed; return whether it was rebuilt."""
        if not self.needs_rebuild(solids):
            self._solids = tuple(solids)
            return False
        self._build(solids)
        return True

    def cast(self, origins: np.ndarray, directions: np.ndarray, max_range: float = np.inf) -> RayHits:
        """Cast rays (unit directions; one origin may be shared) and return their first hits."""
        o, d = _broadcast_rays(origins, directions)
        n = len(d)
        if self._intersector is None or n == 0:
            return _misses(n)
        tri = self._intersector.intersects_first(o, d)
        return self._resolve(o, d, tri, max_range)

    def _resolve(self, o: np.ndarray, d: np.ndarray, tri: np.ndarray, max_range: float) -> RayHits:
        """Exact float64 distances on the triangles Embree reported, cut at max_range."""
        hit = tri >= 0
        safe = np.where(hit, tri, 0)
        normal = self._tri_normal[safe]
        denom = np.einsum("ij,ij->i", normal, d)
        denom[np.abs(denom) < _MIN_DENOM] = _MIN_DENOM
        if o.strides[0] == 0:  # one shared origin: plane offsets relative to it, per triangle
            t = (self._tri_offset - self._tri_normal @ o[0])[safe] / denom
        else:
            t = (self._tri_offset[safe] - np.einsum("ij,ij->i", normal, o)) / denom
        np.maximum(t, 0.0, out=t)
        hit &= t <= max_range
        miss = ~hit
        point = o + t[:, None] * d
        point[miss] = np.nan
        t[miss] = np.inf
        normal *= np.where(denom > 0.0, -1.0, 1.0)[:, None]
        normal[miss] = 0.0
        return RayHits(distance=t, index=np.where(hit, self._tri_solid[safe], -1), normal=normal, point=point)


def _misses(n: int) -> RayHits:
    """A RayHits of n rays that all miss."""
    return RayHits(
        distance=np.full(n, np.inf),
        index=np.full(n, -1, dtype=np.int64),
        normal=np.zeros((n, 3)),
        point=np.full((n, 3), np.nan),
    )
