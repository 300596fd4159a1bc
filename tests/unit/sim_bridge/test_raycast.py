"""Tests of the batch ray caster: analytic cases, pose updates, and agreement with DART's Bullet ray cast."""

from __future__ import annotations

import numpy as np
import pytest

from services.sim_bridge.raycast import BatchRaycaster
from world.geometry import Solid, pose_xyz_yaw


def unit(v: np.ndarray) -> np.ndarray:
    """Rows of v scaled to unit length."""
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def wall(x: float = 2.0, label: int = 7) -> Solid:
    """A thin wall whose near face is the plane x = `x`, large in y and z."""
    return Solid("wall", "box", (0.1, 20.0, 20.0), pose_xyz_yaw(x + 0.05, 0.0, 0.0), label=label)


def test_embree_backend_and_triangle_counts() -> None:
    solids = [
        Solid("b", "box", (1, 1, 1), pose_xyz_yaw(0, 0, 0)),
        Solid("s", "sphere", (0.2, 0.2, 0.2), pose_xyz_yaw(3, 0, 0)),
        Solid("c", "cylinder", (0.1, 0.1, 0.5), pose_xyz_yaw(0, 3, 0)),
    ]
    caster = BatchRaycaster(solids)
    assert caster.backend == "trimesh.ray.ray_pyembree"
    assert caster.num_triangles == 12 + 1280 + 128


def test_wall_distance_is_analytic() -> None:
    caster = BatchRaycaster([wall(2.0)])
    a = np.linspace(-1.2, 1.2, 101)
    d = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
    hits = caster.cast(np.zeros(3), d, max_range=100.0)
    np.testing.assert_allclose(hits.distance, 2.0 / np.cos(a), rtol=0, atol=1e-9)
    assert np.all(hits.index == 0)
    np.testing.assert_allclose(hits.normal, np.tile([-1.0, 0.0, 0.0], (len(a), 1)), atol=1e-12)
    np.testing.assert_allclose(hits.point[:, 0], 2.0, atol=1e-9)


def test_misses_and_max_range() -> None:
    caster = BatchRaycaster([wall(2.0)])
    d = unit(np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))
    hits = caster.cast(np.zeros(3), d, max_range=10.0)
    assert hits.distance[0] == np.inf and hits.index[0] == -1 and np.all(np.isnan(hits.point[0]))
    assert hits.distance[1] == pytest.approx(2.0)
    assert hits.index[2] == -1
    short = caster.cast(np.zeros(3), d, max_range=1.5)
    assert np.all(short.index == -1) and np.all(np.isinf(short.distance))


def test_sphere_matches_analytic_within_faceting() -> None:
    r, c = 0.25, np.array([3.0, 0.2, -0.1])
    caster = BatchRaycaster([Solid("s", "sphere", (r, r, r), pose_xyz_yaw(*c))])
    rng = np.random.default_rng(1)
    d = unit(c + rng.uniform(-0.3, 0.3, (2000, 3)))
    hits = caster.cast(np.zeros(3), d)
    b = d @ c
    disc = b**2 - (c @ c - r**2)
    analytic = np.where(disc >= 0, b - np.sqrt(np.maximum(disc, 0)), np.inf)
    cos_incidence = np.sqrt(np.maximum(disc, 0)) / r
    # hit/miss must agree away from the silhouette, where facets and sphere may differ
    clear = np.abs(disc) > 0.05 * r**2
    assert np.array_equal(np.isfinite(hits.distance[clear]), np.isfinite(analytic[clear]))
    # distance error is the facet depth over cos(incidence): check away from grazing rays
    frontal = cos_incidence > 0.35
    assert frontal.sum() > 500
    assert np.max(np.abs(hits.distance[frontal] - analytic[frontal])) < 2e-3
    assert np.all(np.einsum("ij,ij->i", hits.normal[frontal], d[frontal]) < 0)


def test_per_ray_origins_and_normals_face_the_ray() -> None:
    box = Solid("b", "box", (1.0, 1.0, 1.0), pose_xyz_yaw(0, 0, 0, 0.3), label=3)
    caster = BatchRaycaster([box])
    origins = np.array([[3.0, 0.0, 0.0], [-3.0, 0.0, 0.0], [0.0, 0.0, 3.0], [0.0, 0.0, -3.0]])
    hits = caster.cast(origins, unit(-origins))
    np.testing.assert_allclose(hits.distance[2:], 2.5, atol=1e-9)
    assert np.all(hits.index == 0)
    assert np.all(np.einsum("ij,ij->i", hits.normal, unit(-origins)) < 0)


def test_empty_scene_and_empty_batch() -> None:
    caster = BatchRaycaster([])
    hits = caster.cast(np.zeros(3), unit(np.ones((5, 3))))
    assert np.all(hits.index == -1) and np.all(np.isinf(hits.distance))
    assert caster.backend == "none"
    assert len(BatchRaycaster([wall()]).cast(np.zeros(3), np.zeros((0, 3))).distance) == 0


def door_scene(yaw: float) -> list[Solid]:
    """A room wall and a door leaf hinged at (1, 0.5) about z, closed (yaw 0) along -y."""
    hinge = pose_xyz_yaw(1.0, 0.5, 0.0, yaw)
    leaf_in_hinge = pose_xyz_yaw(0.02, -0.5, 0.0)
    return [wall(4.0, label=1), Solid("door", "box", (0.04, 1.0, 2.0), hinge @ leaf_in_hinge, label=2)]


def test_update_rebuilds_only_when_a_pose_changes() -> None:
    caster = BatchRaycaster(door_scene(0.0))
    ray = np.array([[1.0, 0.0, 0.0]])
    before = caster.cast(np.zeros(3), ray)
    assert before.index[0] == 1 and before.distance[0] == pytest.approx(1.0)
    assert caster.update(door_scene(0.0)) is False
    assert caster.build_count == 1
    assert caster.update(door_scene(np.pi / 2)) is True
    assert caster.build_count == 2
    after = caster.cast(np.zeros(3), ray)
    assert after.index[0] == 0 and after.distance[0] == pytest.approx(4.0)
    assert caster.solids[1].name == "door"


def test_a_moving_solid_rebuilds_only_its_own_mesh_and_hits_stay_exact() -> None:
    room = [wall(4.0, label=1), wall(-3.0, label=3), Solid("ball", "sphere", (0.3, 0.3, 0.3), pose_xyz_yaw(2, 1, 0))]
    caster = BatchRaycaster([*room, door_scene(0.0)[1]])
    rng = np.random.default_rng(3)
    origins, rays = rng.uniform(-0.5, 0.5, (400, 3)), unit(rng.normal(size=(400, 3)))
    for k, yaw in enumerate((0.4, 0.9, 1.4)):
        solids = [*room, door_scene(yaw)[1]]
        assert caster.update(solids) is True
        assert caster.static_build_count == 2  # the room once without the door, then never again
        assert caster.build_count == k + 2
        fresh = BatchRaycaster(solids)
        got, want = caster.cast(origins, rays), fresh.cast(origins, rays)
        np.testing.assert_array_equal(got.index, want.index)
        np.testing.assert_allclose(got.distance, want.distance, rtol=1e-12)
        np.testing.assert_allclose(got.normal, want.normal, atol=1e-12)
        np.testing.assert_allclose(got.point, want.point, atol=1e-12)
        assert (got.index == 3).sum() > 10 and (got.index == 0).sum() > 10  # the door and the room both seen
        shared, fresh_shared = caster.cast(origins[0], rays), fresh.cast(origins[0], rays)  # one origin: the cone
        np.testing.assert_array_equal(shared.index, fresh_shared.index)
        np.testing.assert_allclose(shared.distance, fresh_shared.distance, rtol=1e-12)
        assert (shared.index == 3).sum() > 5  # some rays from the shared origin meet the door


def test_update_rebuilds_when_solids_are_added() -> None:
    caster = BatchRaycaster(door_scene(0.0)[:1])
    assert caster.update(door_scene(0.0)) is True
    assert caster.cast(np.zeros(3), np.array([[1.0, 0.0, 0.0]])).index[0] == 1


# --- agreement with DART's Bullet ray cast -------------------------------------------------------


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random 3x3 rotation matrix."""
    q = unit(rng.normal(size=4))
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def random_solids(rng: np.random.Generator, n: int = 20) -> list[Solid]:
    """n random boxes and spheres in a 4 m cube around the origin."""
    solids = []
    for i in range(n):
        pose = np.eye(4)
        pose[:3, 3] = rng.uniform(-2.0, 2.0, 3)
        if i % 2 == 0:
            pose[:3, :3] = random_rotation(rng)
            size = tuple(rng.uniform(0.1, 1.0, 3))
            solids.append(Solid(f"box{i}", "box", size, pose))
        else:
            r = float(rng.uniform(0.05, 0.35))
            solids.append(Solid(f"sphere{i}", "sphere", (r, r, r), pose))
    return solids


def inside_any(p: np.ndarray, solids: list[Solid], margin: float = 0.01) -> bool:
    """Whether a point is inside (or within margin of) any box or sphere."""
    for s in solids:
        local = s.pose[:3, :3].T @ (p - s.pose[:3, 3])
        if s.kind == "sphere" and np.linalg.norm(local) < s.size[0] + margin:
            return True
        if s.kind == "box" and np.all(np.abs(local) < np.asarray(s.size) / 2 + margin):
            return True
    return False


def dart_group(solids: list[Solid]) -> tuple:
    """A Bullet collision group of the solids as shapes on welded bodies of one skeleton."""
    dart = pytest.importorskip("dartpy")
    skel = dart.dynamics.Skeleton("scene")
    for s in solids:
        joint, body = skel.createWeldJointAndBodyNodePair()
        T = dart.math.Isometry3()
        T.set_matrix(np.asarray(s.pose, dtype=np.float64))
        joint.setTransformFromParentBodyNode(T)
        body.setName(f"body_{s.name}")
        shape = (
            dart.dynamics.BoxShape(np.asarray(s.size, dtype=np.float64))
            if s.kind == "box"
            else dart.dynamics.SphereShape(float(s.size[0]))
        )
        node = body.createShapeNode(shape, s.name)
        node.createCollisionAspect()
    detector = dart.collision.BulletCollisionDetector()
    group = detector.createCollisionGroup()
    group.addShapeFramesOf(skel)
    return dart, skel, detector, group


def test_agrees_with_dart_bullet_raycast() -> None:
    rng = np.random.default_rng(7)
    solids = random_solids(rng)
    dart, _skel, _det, group = dart_group(solids)
    index_of = {s.name: i for i, s in enumerate(solids)}
    origins = []
    while len(origins) < 300:
        p = rng.uniform(-3.0, 3.0, 3)
        if not inside_any(p, solids):
            origins.append(p)
    origins = np.array(origins)
    # aim half of the rays at solids so that most rays hit something
    aims = np.array([solids[i].pose[:3, 3] for i in rng.integers(0, len(solids), len(origins))])
    targets = np.where((np.arange(len(origins)) % 2 == 0)[:, None], aims, rng.uniform(-3, 3, origins.shape))
    d = unit(targets - origins)
    length = 8.0
    hits = BatchRaycaster(solids).cast(origins, d, max_range=length)

    option, result = dart.collision.RaycastOption(), dart.collision.RaycastResult()
    agree = 0
    n_hits = 0
    for k in range(len(origins)):
        if group.raycast(origins[k], origins[k] + length * d[k], option, result):
            h = result.mRayHits[0]
            dist = h.mFraction * length
            solid = index_of[h.mCollisionObject.getShapeFrame().asShapeNode().getName()]
            n_hits += 1
            ok = hits.index[k] == solid and abs(hits.distance[k] - dist) < 2e-3
        else:
            ok = hits.index[k] == -1
        agree += bool(ok)
    assert n_hits > 150
    assert agree / len(origins) >= 0.99, f"{agree}/{len(origins)} rays agree"


def test_the_cone_prefilter_keeps_exactly_the_rays_the_slab_test_keeps() -> None:
    from services.sim_bridge.raycast import _meets_box, _meets_box_from

    rng = np.random.default_rng(11)
    kept = 0
    for trial in range(200):
        lower = rng.uniform(-2.0, 2.0, 3)
        upper = lower + rng.uniform(0.01, 1.5, 3)
        origin = rng.uniform(-3.0, 3.0, 3) if trial % 10 else (lower + upper) / 2  # some from inside the box
        d = unit(rng.normal(size=(2000, 3)))
        d[:5] = unit((lower + upper) / 2 - origin)  # aimed at the centre
        d[5] = unit(upper - origin)  # at a corner
        reach = rng.uniform(0.0, 8.0, len(d))
        want = _meets_box(np.broadcast_to(origin, d.shape), d, lower, upper, reach)
        got = _meets_box_from(origin, d, lower, upper, reach)
        np.testing.assert_array_equal(got, want)
        kept += int(want.sum())
    assert kept > 10_000  # rays into the box, not only misses, were compared
