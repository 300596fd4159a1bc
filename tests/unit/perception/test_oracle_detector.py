"""The oracle detector and depth back-projection: synthetic frames and frames of the real simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.perception.oracle import oracle_detections
from services.sim_bridge.core import Readings, SimCore
from services.sim_bridge.settings import SimBridgeSettings
from world.arrangement import Arrangement, ObjectInstance
from world.camera import backproject, object_center, pixel_points, reference_stride, scaled_pixels
from world.grid import GridSpec
from world.objects import OBJECT_SHAPES
from world.scene import load_scene
from world.sensors import CameraSpec, intrinsics
from world.vocabulary import class_id, encode_label

SPEC = CameraSpec()
K = intrinsics(SPEC)
# Camera at (0, 0, 1) looking along map +x: optical z -> map x, optical x -> map -y, optical y -> map -z.
T_LOOK_X = np.array([[0.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0]])


def wall(depth: float = 2.0) -> np.ndarray:
    """A constant z-depth image."""
    return np.full((SPEC.height, SPEC.width), depth, dtype=np.float32)


def sphere_depth(center: np.ndarray, radius: float) -> np.ndarray:
    """Z-depth image (NaN off the sphere) of a sphere at `center` in the optical frame."""
    u, v = np.meshgrid(np.arange(SPEC.width, dtype=float), np.arange(SPEC.height, dtype=float))
    d = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)
    a = np.sum(d * d, axis=-1)
    b = -2.0 * d @ center
    c = center @ center - radius**2
    disc = b * b - 4 * a * c
    t = (-b - np.sqrt(np.where(disc >= 0, disc, np.nan))) / (2 * a)
    return t.astype(np.float32)  # z of the ray with z = 1 is t


# ------------------------------------------------------------------------------------ synthetic


def test_patch_on_a_wall_gives_class_box_and_position() -> None:
    labels = np.zeros((SPEC.height, SPEC.width), dtype=np.uint16)
    apple = encode_label(class_id("apple"), 2)
    labels[40:60, 70:90] = apple
    labels[100:, :] = encode_label(class_id("fridge"), 0)
    dets = {d.cls_id: d for d in oracle_detections(labels, wall(2.0), K, T_LOOK_X)}
    assert set(dets) == {class_id("apple"), class_id("fridge")}
    d = dets[class_id("apple")]
    assert d.score == 1.0 and d.instance_hint == 2 and d.n_points == 400
    assert d.box == (70, 40, 90, 60)
    # the patch spans pixels 70..89 x 40..59: in the map, y = -(u - cx) z / f, z = 1 - (v - cy) z / f
    f, cx, cy = K[0, 0], K[0, 2], K[1, 2]
    y_mid, z_mid = -(79.5 - cx) * 2.0 / f, 1.0 - (49.5 - cy) * 2.0 / f
    px = 2.0 / f  # metres per pixel on the wall
    spread = np.ptp(np.percentile(np.arange(20), [5, 95]))  # of the 20 pixel centres across
    assert d.extent == pytest.approx([0.0, spread * px, spread * px], abs=1e-6)
    # an object's position is its center behind the visible surface: depth assumed equal to the width
    width = np.ptp(np.percentile(np.arange(20), [2, 98])) * px
    assert d.position == pytest.approx([2.0 + width / 2, y_mid, z_mid], abs=0.01)  # viewed off-axis
    fridge = dets[class_id("fridge")]  # a receptacle: the box of what is seen
    assert fridge.instance_hint == 0 and fridge.box == (0, 100, 160, 120)
    lo, hi = fridge.bounds()
    assert lo[0] == pytest.approx(2.0) and hi[0] == pytest.approx(2.0)
    assert hi[2] == pytest.approx(1.0 - (100 + 0.05 * 19 - cy) * 2.0 / f, abs=0.01)


def test_sphere_center_from_its_visible_surface() -> None:
    center = np.array([0.1, -0.05, 1.5])  # optical frame
    depth = sphere_depth(center, 0.08)
    labels = np.where(np.isfinite(depth), encode_label(class_id("lettuce"), 1), 0).astype(np.uint16)
    (d,) = oracle_detections(labels, depth, K, T_LOOK_X)
    truth = T_LOOK_X[:3, :3] @ center + T_LOOK_X[:3, 3]
    assert np.linalg.norm(np.asarray(d.position) - truth) < 0.015
    assert np.linalg.norm(np.median(pixel_points(depth, K, T_LOOK_X)[labels > 0], axis=0) - truth) > 0.04


def test_small_masks_invalid_depth_and_unlabelled_pixels_are_skipped() -> None:
    labels = np.zeros((SPEC.height, SPEC.width), dtype=np.uint16)
    labels[10:12, 10:11] = encode_label(class_id("egg"), 1)  # 2 pixels
    labels[50:60, 50:60] = encode_label(class_id("mug"), 1)
    labels[0, 0] = 7  # class 0 ("none") with an instance number
    depth = wall()
    depth[50:60, 50:55] = np.nan
    dets = oracle_detections(labels, depth, K, T_LOOK_X, min_pixels=4)
    assert [(d.cls_id, d.n_points, d.box) for d in dets] == [(class_id("mug"), 50, (50, 50, 60, 60))]
    assert oracle_detections(np.zeros_like(labels), depth, K, T_LOOK_X) == []
    with pytest.raises(ValueError, match="shape"):
        oracle_detections(labels[:10], depth, K, T_LOOK_X)


def test_backproject_matches_pixel_points_and_strides() -> None:
    depth = wall(3.0)
    depth[:, :40] = np.nan
    pts = backproject(depth, K, T_LOOK_X)
    assert pts.shape == (SPEC.height * (SPEC.width - 40), 3)
    assert np.allclose(pts[:, 0], 3.0)
    full = pixel_points(depth, K, T_LOOK_X)
    assert np.allclose(backproject(depth, K, T_LOOK_X, stride=4), full[::4, ::4][np.isfinite(full[::4, ::4, 0])])
    assert backproject(np.full((4, 4), np.nan), K, T_LOOK_X).shape == (0, 3)
    with pytest.raises(ValueError):
        backproject(depth, K, T_LOOK_X, stride=0)


def test_object_center_of_a_box_seen_on_its_diagonal() -> None:
    # the two visible faces of a 0.2 m cube rotated 45 degrees, camera at the origin looking along +x
    s = np.linspace(0.0, 0.2, 21)
    h = np.linspace(0.0, 0.2, 11)
    r = math.sqrt(0.5)
    faces = [np.array([2.0 + r * a, sign * r * a, z]) for a in s for z in h for sign in (1.0, -1.0)]
    c = object_center(np.array(faces), np.zeros(2))
    assert c == pytest.approx([2.0 + 0.2 * r, 0.0, 0.1], abs=0.01)


# ------------------------------------------------------------------------------------ real simulator

# a checkerboard of 0.25 m cells (front row x 2.45, back row x 2.8): nothing hides anything from -x
TABLE_OBJECTS = (("container", 2.45, 1.375), ("apple", 2.45, 1.875), ("egg", 2.8, 1.625), ("mug", 2.8, 2.125))


def table_arrangement(scene_name: str) -> Arrangement:
    """Objects spread over the table so that none hides another from its -x side."""
    objects = tuple(ObjectInstance(cls=c, instance=0, receptacle="table_top", receptacle_kind="table top",
                                   x=x, y=y, z=0.75) for c, x, y in TABLE_OBJECTS)
    return Arrangement(scene_name=scene_name, seed=0, objects=objects)


def camera_frame(core: SimCore) -> Readings:
    """Step the simulation until a camera reading is due."""
    for _ in range(1000):
        r = core.step()
        if r.camera is not None:
            return r
    raise AssertionError("no camera frame in 1000 steps")


@pytest.fixture(scope="module")
def table_core() -> SimCore:
    """The default scene with objects on the table, the robot 1.5 m in front of it."""
    settings = SimBridgeSettings()
    scene = load_scene(settings.scene_file)
    core = SimCore(settings, scene, table_arrangement(scene.name))
    core.sim.robot.set_base_pose(0.9, 1.75, 0.0)
    return core


def test_oracle_positions_match_sim_truth(table_core: SimCore) -> None:
    r = camera_frame(table_core)
    assert r.camera_pose is not None and 0.8 < r.camera_pose[2, 3] < 1.3
    dets = oracle_detections(r.camera.labels, r.camera.depth, intrinsics(table_core.camera_spec), r.camera_pose)
    truth = {(class_id(o.cls), o.instance + 1): o for o in table_core.sim.arrangement.objects}
    objects = [d for d in dets if d.instance_hint]
    assert {(d.cls_id, d.instance_hint) for d in objects} == set(truth)
    grid = GridSpec.covering(0.0, 0.0, 5.45, 4.4, 0.25)
    for d in objects:
        o = truth[(d.cls_id, d.instance_hint)]
        true_center = np.array([o.x, o.y, o.z + OBJECT_SHAPES[o.cls].height / 2])
        assert np.linalg.norm(np.asarray(d.position) - true_center) < 0.05, o.name
        got, want = grid.cells_of(np.asarray(d.position)[:2]), grid.cells_of(true_center[:2])
        assert (got[0][0], got[1][0]) == (want[0][0], want[1][0]), o.name
        assert d.bounds()[0][2] == pytest.approx(0.75, abs=0.03), o.name  # bottom on the table
    table = next(d for d in dets if d.cls_id == class_id("table top"))
    assert table.bounds()[1][2] == pytest.approx(0.75, abs=0.01)


def test_a_finer_camera_detects_by_the_same_pixel_rules() -> None:
    # thresholds are set for 160x120: a 5-pixel sliver is seen, a 3-pixel one is not, at either resolution
    labels = np.zeros((SPEC.height, SPEC.width), dtype=np.uint16)
    labels[40:45, 70] = encode_label(class_id("fork"), 1)
    labels[40:43, 100] = encode_label(class_id("knife"), 2)
    fine = CameraSpec(width=2 * SPEC.width, height=2 * SPEC.height)
    K_fine = intrinsics(fine)
    for spec, k, lab in ((SPEC, K, labels), (fine, K_fine, labels.repeat(2, 0).repeat(2, 1))):
        depth = np.full((spec.height, spec.width), 2.0, dtype=np.float32)
        dets = {d.cls_id: d for d in oracle_detections(lab, depth, k, T_LOOK_X, min_pixels=4)}
        assert set(dets) == {class_id("fork")}, spec
        assert dets[class_id("fork")].position == pytest.approx(
            oracle_detections(labels, wall(2.0), K, T_LOOK_X)[0].position, abs=0.01)
    assert scaled_pixels(4, (240, 320)) == 16
    assert reference_stride((240, 320)) == 2 and reference_stride((120, 160)) == 1
