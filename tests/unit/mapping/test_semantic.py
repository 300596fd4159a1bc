"""The live semantic map: moving-average update, coverage, instance tracks, counting and containment."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.mapping.semantic import (
    CameraView,
    ObjectTrack,
    SemanticMap,
    SemanticMapSettings,
    count_inner,
    held_by,
    in_view,
    inside,
    on_top,
)
from services.perception.oracle import oracle_detections
from services.sim_bridge.core import SimCore
from services.sim_bridge.settings import SimBridgeSettings
from world.arrangement import Arrangement, ObjectInstance
from world.camera import backproject
from world.detection import Detection
from world.grid import GridSpec
from world.robot import ARM_HOME
from world.scene import load_scene
from world.sensors import intrinsics
from world.vocabulary import CLASS_NAMES, class_id

C = len(CLASS_NAMES)
APPLE, MUG, EGG = class_id("apple"), class_id("mug"), class_id("egg")
FRIDGE, TABLE, SINK = class_id("fridge"), class_id("table top"), class_id("sink")
GRID = GridSpec(0.0, 0.0, 0.25, 8, 6)  # 2 m x 1.5 m


def det(cls_id: int, xyz: tuple[float, float, float], size: float = 0.08, score: float = 1.0,
        n: int = 100) -> Detection:
    """A detection of a cube of side `size` centred at `xyz`."""
    return Detection(cls_id, score, (0, 0, 1, 1), xyz, (size, size, size), n)


def floor_points(x0: float, x1: float, y0: float, y1: float, step: float = 0.05) -> np.ndarray:
    """A grid of floor points over a rectangle."""
    xs, ys = np.meshgrid(np.arange(x0, x1, step), np.arange(y0, y1, step))
    return np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)


def track(cls_id: int, lo: tuple[float, float, float], hi: tuple[float, float, float]) -> ObjectTrack:
    """A track with a given box."""
    lo_, hi_ = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    return ObjectTrack(cls_id, (lo_ + hi_) / 2, hi_ - lo_)


# ------------------------------------------------------------------------------------ update rule


def test_moving_average_in_the_footprint_only() -> None:
    m = SemanticMap(GRID, C, SemanticMapSettings(alpha=0.5))
    seen = floor_points(0.0, 1.0, 0.0, 1.5)  # columns 0..3
    apple = det(APPLE, (0.375, 0.625, 0.05))  # cell (2, 1)
    for n in range(1, 4):
        footprint = m.update([apple], seen)
        assert m.probs[2, 1, APPLE] == pytest.approx(1 - 0.5**n)
    assert footprint[:, :4].all() and not footprint[:, 4:].any()
    assert m.probs[..., APPLE].sum() == pytest.approx(m.probs[2, 1, APPLE])
    assert np.array_equal(m.coverage, footprint)
    m.update([], floor_points(0.0, 2.0, 0.0, 1.5), looking_at(apple.position, 1.5))  # in view, no apple: decays
    assert m.probs[2, 1, APPLE] == pytest.approx(0.5 * (1 - 0.5**3))
    m.probs[1, 6, MUG] = 0.7
    m.update([], seen)  # cell (1, 6) not seen: unchanged
    assert m.probs[1, 6, MUG] == pytest.approx(0.7)
    assert m.coverage.all()


def test_a_frame_that_did_not_see_an_object_keeps_its_class_in_its_cells() -> None:
    m = SemanticMap(GRID, C, SemanticMapSettings(alpha=0.5))
    seen = floor_points(0.0, 1.0, 0.0, 1.5)
    apple = det(APPLE, (0.375, 0.625, 0.05))
    for _ in range(3):
        m.update([apple], seen, looking_at(apple.position, 1.0))
    before = m.probs.copy()
    m.update([], seen, looking_at(apple.position, 0.5))  # something 0.5 m in front of the camera hides it
    assert m.probs[2, 1, APPLE] == pytest.approx(before[2, 1, APPLE])  # not seen: no evidence it left
    assert m.probs[2, 1, MUG] == before[2, 1, MUG] == 0.0
    m.update([], seen)  # without a view nothing is known to be in view either
    assert m.probs[2, 1, APPLE] == pytest.approx(before[2, 1, APPLE])
    m.update([], seen, looking_at(apple.position, 1.5))  # in view, unoccluded, not detected: it decays
    assert m.probs[2, 1, APPLE] == pytest.approx(0.5 * before[2, 1, APPLE])


def test_scores_and_box_footprints() -> None:
    m = SemanticMap(GRID, C, SemanticMapSettings(alpha=1.0))
    table = Detection(TABLE, 0.9, (0, 0, 10, 10), (1.0, 0.75, 0.7), (0.4, 0.4, 0.1), 500)
    m.update([table, det(MUG, (0.9, 0.6, 0.8), score=0.6), det(MUG, (0.9, 0.6, 0.8), score=0.4)], np.zeros((0, 3)))
    assert np.count_nonzero(m.probs[..., TABLE]) == 2 * 2  # x 0.8..1.2, y 0.55..0.95
    assert m.probs[2, 3, TABLE] == pytest.approx(0.9)
    assert m.probs[2, 3, MUG] == pytest.approx(0.6)  # the best score of the cell
    assert m.coverage.sum() == 4  # no depth points: the detections' cells only


def test_coverage_needs_enough_points() -> None:
    m = SemanticMap(GRID, C, SemanticMapSettings(min_points_seen=3))
    pts = np.array([[0.1, 0.1, 0.0]] * 2 + [[0.6, 0.1, 1.5]] * 3 + [[-1.0, 0.1, 0.0]] * 5)
    m.update([], pts)
    assert m.coverage.sum() == 1 and m.coverage[0, 2]


def test_snapshot_init_from_and_best_cells() -> None:
    m = SemanticMap(GRID, C)
    memory = np.zeros((*GRID.shape, C), dtype=np.float32)
    memory[1, 2, APPLE], memory[3, 4, APPLE], memory[0, 0, APPLE] = 0.4, 0.9, 0.1
    m.init_from(memory)
    assert m.best_cells(APPLE) == [(3, 4, pytest.approx(0.9)), (1, 2, pytest.approx(0.4)),
                                   (0, 0, pytest.approx(0.1))]
    assert m.best_cells(APPLE, k=1) == [(3, 4, pytest.approx(0.9))]
    assert m.best_cells(APPLE, min_prob=0.2)[-1][:2] == (1, 2)
    probs, coverage = m.snapshot()
    assert probs.shape == (6, 8, C) and not coverage.any()
    probs[...] = 0
    assert m.probs[3, 4, APPLE] == pytest.approx(0.9)
    with pytest.raises(ValueError, match="shape"):
        m.init_from(np.zeros((2, 2, C)))
    with pytest.raises(ValueError, match="class id"):
        m.update([det(C, (0.1, 0.1, 0.1))], np.zeros((0, 3)))


# ------------------------------------------------------------------------------------ tracks


def test_tracks_merge_across_frames_not_within_one() -> None:
    m = SemanticMap(GRID, C, SemanticMapSettings(min_observations=2))
    rng = np.random.default_rng(0)
    for _ in range(5):
        jitter = rng.normal(0.0, 0.02, 3)
        a = det(MUG, tuple(np.array([0.5, 0.5, 0.8]) + jitter))
        b = det(MUG, tuple(np.array([0.56, 0.5, 0.8]) - jitter))  # its neighbour, 6 cm away
        m.update([a, b], np.zeros((0, 3)))
    assert m.count(MUG) == 2
    m.update([det(MUG, (1.5, 1.0, 0.8))], np.zeros((0, 3)))
    assert m.count(MUG) == 2 and len(m.tracks(MUG, confirmed=False)) == 3  # seen once: not counted yet
    m.update([det(MUG, (1.52, 1.0, 0.8))], np.zeros((0, 3)))
    assert m.count(MUG) == 3 and m.count(APPLE) == 0
    m.update([det(APPLE, (1.0, 1.0, 0.8), score=0.1)] * 3, np.zeros((0, 3)))  # below min_score
    assert m.tracks(APPLE, confirmed=False) == []


def looking_at(target: tuple[float, float, float], depth_m: float, shape: tuple[int, int] = (120, 160)) -> CameraView:
    """A camera 1 m in front of a point (along -x), looking at it, whose depth image ends at `depth_m`."""
    tx, ty, tz = target
    # optical frame: z forward (+x of the map), x right (-y), y down (-z)
    T = np.eye(4)
    T[:3, :3] = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    T[:3, 3] = (tx - 1.0, ty, tz)
    return CameraView(np.full(shape, depth_m), intrinsics(), T)


def test_in_view_needs_the_image_a_clear_line_and_enough_pixels() -> None:
    s = SemanticMapSettings()
    target = (1.0, 0.5, 0.8)
    clear, blocked = looking_at(target, 3.0), looking_at(target, 0.5)
    assert in_view(clear, np.array([target]), np.array([0.08]), s).tolist() == [True]
    assert in_view(blocked, np.array([target]), np.array([0.08]), s).tolist() == [False]  # something in front
    assert in_view(clear, np.array([(1.0, 3.0, 0.8)]), np.array([0.08]), s).tolist() == [False]  # out of the image
    assert in_view(clear, np.array([(0.0, 0.5, 0.8)]), np.array([0.08]), s).tolist() == [False]  # behind the camera
    assert in_view(clear, np.array([target]), np.array([0.01]), s).tolist() == [False]  # too small there


def test_a_track_detected_in_few_of_the_frames_that_showed_it_does_not_count() -> None:
    m = SemanticMap(GRID, C, SemanticMapSettings(min_observations=2, min_detection_rate=0.3))
    spot, steady = (1.0, 0.5, 0.8), (1.0, 0.9, 0.8)
    view = looking_at((1.0, 0.7, 0.8), 3.0)
    for i in range(10):  # both places in view in every frame; one detected twice, the other every time
        dets = [det(MUG, steady)] + ([det(APPLE, spot, score=0.5)] if i in (3, 7) else [])
        m.update(dets, np.zeros((0, 3)), view)
    flicker = m.tracks(APPLE, confirmed=False)
    assert len(flicker) == 1 and flicker[0].observations == 2 and flicker[0].in_view == 7  # frames 3..9
    assert m.count(APPLE) == 0 and m.count(MUG) == 1
    # frames with the place hidden (a door in front) do not count against it
    hidden = SemanticMap(GRID, C, SemanticMapSettings(min_observations=2, min_detection_rate=0.3))
    for i in range(10):
        hidden.update([det(APPLE, spot)] if i in (3, 7) else [], np.zeros((0, 3)), looking_at(spot, 0.4))
    assert hidden.count(APPLE) == 1
    # without views (no camera information) every track counts as before
    blind = SemanticMap(GRID, C, SemanticMapSettings(min_observations=2))
    for i in range(10):
        blind.update([det(APPLE, spot)] if i in (3, 7) else [], np.zeros((0, 3)))
    assert blind.count(APPLE) == 1


def test_a_track_whose_detections_scored_low_does_not_count_with_a_score_floor() -> None:
    floor = SemanticMap(GRID, C, SemanticMapSettings(min_observations=2, min_track_score=0.45))
    plain = SemanticMap(GRID, C, SemanticMapSettings(min_observations=2))
    for m in (floor, plain):
        for score in (0.4, 0.42, 0.38):
            m.update([det(APPLE, (1.0, 0.5, 0.8), score=score), det(MUG, (1.0, 0.9, 0.8), score=0.7)], np.zeros((0, 3)))
    assert floor.count(APPLE) == 0 and floor.count(MUG) == 1
    assert plain.count(APPLE) == 1 and plain.count(MUG) == 1


def test_a_track_opened_by_a_partial_view_is_fused_later() -> None:
    m = SemanticMap(GRID, C, SemanticMapSettings(object_merge_radius=0.12, min_observations=1))
    m.update([det(MUG, (0.5, 0.5, 0.8), size=0.02)], np.zeros((0, 3)))  # a sliver of it
    m.update([det(MUG, (0.7, 0.5, 0.8), size=0.02)], np.zeros((0, 3)))  # the other end: 0.2 m away
    assert m.count(MUG) == 2
    for _ in range(4):
        m.update([det(MUG, (0.6, 0.5, 0.8), size=0.02)], np.zeros((0, 3)))  # the whole mug
    (t,) = m.tracks(MUG)
    assert t.observations == 6 and t.position == pytest.approx([0.6, 0.5, 0.8], abs=0.03)


def test_receptacle_boxes_grow_by_union() -> None:
    m = SemanticMap(GRID, C)
    left = Detection(FRIDGE, 1.0, (0, 0, 1, 1), (1.0, 0.5, 0.9), (0.01, 0.6, 1.8), 900)
    side = Detection(FRIDGE, 1.0, (0, 0, 1, 1), (1.35, 0.2, 0.9), (0.7, 0.01, 1.8), 900)
    m.update([left], np.zeros((0, 3)))
    m.update([side], np.zeros((0, 3)))
    (t,) = m.tracks(FRIDGE)
    lo, hi = t.bounds()
    assert lo == pytest.approx([0.995, 0.195, 0.0]) and hi == pytest.approx([1.7, 0.8, 1.8])
    assert t.observations == 2
    far = Detection(FRIDGE, 1.0, (0, 0, 1, 1), (0.3, 1.2, 0.9), (0.2, 0.2, 1.8), 900)
    m.update([far], np.zeros((0, 3)))
    assert len(m.tracks(FRIDGE, confirmed=False)) == 2


def test_inside_on_top_and_held_by() -> None:
    fridge = track(FRIDGE, (1.0, 0.2, 0.0), (1.7, 0.8, 1.8))
    table = track(TABLE, (0.0, 0.0, 0.0), (0.8, 0.6, 0.75))
    in_fridge = track(APPLE, (1.3, 0.4, 0.9), (1.38, 0.48, 0.98))
    on_fridge = track(APPLE, (1.3, 0.4, 1.8), (1.38, 0.48, 1.88))
    on_table = track(MUG, (0.3, 0.3, 0.76), (0.38, 0.38, 0.86))
    assert inside(in_fridge, fridge) and not on_top(in_fridge, fridge)
    assert on_top(on_fridge, fridge) and not inside(on_fridge, fridge)
    assert not inside(on_table, fridge) and not on_top(on_table, fridge)
    assert on_top(on_table, table) and not inside(on_table, table)
    assert held_by(in_fridge, fridge) and not held_by(on_fridge, fridge)  # openable: inside only
    assert held_by(on_table, table)  # open receptacle: on its top counts
    floating = track(MUG, (0.3, 0.3, 1.2), (0.38, 0.38, 1.3))
    assert not held_by(floating, table)
    inner = np.array([[1.35, 0.5, 1.0], [1.35, 0.5, 1.79], [0.4, 0.3, 0.8], [0.4, 0.3, 0.5]])
    assert count_inner(fridge, inner) == 1 and count_inner(table, inner) == 1


def test_contained_in_needs_a_looked_into_container() -> None:
    m = SemanticMap(GRID, C, SemanticMapSettings(min_observations=1, min_inner_points=5))
    assert m.contained_in(APPLE, FRIDGE) is None  # never seen
    front = Detection(FRIDGE, 1.0, (0, 0, 1, 1), (1.0, 0.5, 0.9), (0.01, 0.6, 1.8), 900)
    m.update([front], np.array([[1.0, 0.5, 0.9]] * 50))  # closed door: its front face only
    assert m.contained_in(APPLE, FRIDGE) is None
    box = Detection(FRIDGE, 1.0, (0, 0, 1, 1), (1.35, 0.5, 0.9), (0.7, 0.6, 1.8), 900)
    interior = np.array([[1.6, 0.5, 1.2]] * 50)
    m.update([box], interior)
    assert m.contained_in(APPLE, FRIDGE) is False  # looked in, no apple
    m.update([det(APPLE, (1.3, 0.5, 0.95))], interior)
    assert m.contained_in(APPLE, FRIDGE) is True and m.contained_in(MUG, FRIDGE) is False


# ------------------------------------------------------------------------------------ real simulator

ROOM_GRID = GridSpec.covering(0.0, 0.0, 5.45, 4.4, 0.25)
LOOK_DOWN = np.array(ARM_HOME) + np.array([0.0, 0.5, 0.0, -1.1, 0.0, 0.0])  # camera ~1.0 m, 32 deg down


def obj(cls: str, instance: int, receptacle: str, kind: str, x: float, y: float, z: float) -> ObjectInstance:
    """One placed object."""
    return ObjectInstance(cls=cls, instance=instance, receptacle=receptacle, receptacle_kind=kind, x=x, y=y, z=z)


@pytest.fixture
def kitchen() -> tuple[SimCore, SemanticMap]:
    """The default scene with an apple in the fridge, an apple and two mugs on the table, an egg in the sink."""
    settings = SimBridgeSettings()
    scene = load_scene(settings.scene_file)
    objects = (
        obj("apple", 0, "fridge", "fridge", 5.15, 1.0, 0.9),
        obj("apple", 1, "table_top", "table top", 2.45, 1.6, 0.75),
        obj("mug", 0, "table_top", "table top", 2.62, 1.88, 0.75),
        obj("mug", 1, "table_top", "table top", 2.8, 1.7, 0.75),
        obj("egg", 0, "sink", "sink", 4.0, 4.0, 0.82),
    )
    core = SimCore(settings, scene, Arrangement(scene_name=scene.name, seed=0, objects=objects))
    return core, SemanticMap(ROOM_GRID, C)


def observe(core: SimCore, m: SemanticMap, pose: tuple[float, float, float], frames: int = 3) -> None:
    """Teleport the base and integrate a few camera frames through the oracle."""
    core.sim.robot.set_base_pose(*pose)
    K = intrinsics(core.camera_spec)
    done = 0
    while done < frames:
        r = core.step()
        if r.camera is None or r.camera_pose is None:
            continue
        dets = oracle_detections(r.camera.labels, r.camera.depth, K, r.camera_pose)
        m.update(dets, backproject(r.camera.depth, K, r.camera_pose))
        done += 1


def test_map_of_a_view_of_the_table(kitchen: tuple[SimCore, SemanticMap]) -> None:
    core, m = kitchen
    observe(core, m, (1.2, 1.75, 0.0))  # facing +x, the table 1 m ahead
    rows, cols, _ = ROOM_GRID.cells_of(np.array([[2.62, 1.88], [2.45, 1.6]]))
    assert m.probs[rows[0], cols[0], MUG] > 0.8 and m.probs[rows[1], cols[1], APPLE] > 0.8
    assert m.probs[rows[0], cols[0], APPLE] < 0.2
    r, c, _ = ROOM_GRID.cells_of(np.array([[2.7, 1.75], [0.5, 1.75], [0.2, 1.0]]))
    assert m.coverage[r[0], c[0]]  # in front
    assert not m.coverage[r[1], c[1]] and not m.coverage[r[2], c[2]]  # behind the camera
    assert m.best_cells(MUG, k=2)[0][:2] in {(int(r), int(c)) for r, c in zip(*ROOM_GRID.cells_of(
        np.array([[2.62, 1.88], [2.8, 1.7]]))[:2], strict=True)}


def test_counting_from_several_poses(kitchen: tuple[SimCore, SemanticMap]) -> None:
    core, m = kitchen
    for pose in [(1.4, 1.8, 0.0), (2.6, 0.6, math.pi / 2), (3.8, 1.9, math.pi), (2.6, 3.0, -math.pi / 2)]:
        observe(core, m, pose)
    assert m.count(MUG) == 2
    assert m.count(APPLE) == 1  # the one in the fridge is behind a closed door
    assert m.count(class_id("bowl")) == 0
    assert sorted(round(float(t.position[0]), 1) for t in m.tracks(MUG)) == [2.6, 2.8]


def test_containment_in_the_fridge_and_the_sink(kitchen: tuple[SimCore, SemanticMap]) -> None:
    core, m = kitchen
    assert m.contained_in(APPLE, FRIDGE) is None
    observe(core, m, (3.4, 1.07, 0.0))  # facing the closed fridge
    assert m.contained_in(APPLE, FRIDGE) is None  # seen, not looked into
    core.sim.set_door_angle("fridge", 1.5)
    observe(core, m, (3.4, 1.07, 0.0))
    assert m.contained_in(APPLE, FRIDGE) is True
    observe(core, m, (1.4, 1.8, 0.0))  # the table
    assert m.count(APPLE) == 2 and m.count(MUG) == 2
    assert m.contained_in(MUG, FRIDGE) is False
    assert m.contained_in(MUG, TABLE) is True and m.contained_in(APPLE, TABLE) is True
    assert m.contained_in(EGG, SINK) is None  # the sink's top not seen yet
    core.sim.robot.set_arm_positions(LOOK_DOWN)
    observe(core, m, (4.0, 3.0, math.pi / 2))
    assert m.contained_in(EGG, SINK) is True and m.contained_in(MUG, SINK) is False


def test_a_misread_object_does_not_count_beside_the_better_supported_class() -> None:
    from services.mapping.semantic import ObjectTrack, SemanticMapSettings, confirmed_tracks

    s = SemanticMapSettings()
    apple = ObjectTrack(class_id("apple"), np.array([2.32, 1.78, 0.79]), np.full(3, 0.08), observations=24, score=0.6)
    ghost = ObjectTrack(class_id("tomato"), np.array([2.34, 1.78, 0.80]), np.full(3, 0.07), observations=3, score=0.5)
    apart = ObjectTrack(class_id("tomato"), np.array([2.52, 1.78, 0.80]), np.full(3, 0.07), observations=3, score=0.5)
    assert confirmed_tracks([apple, ghost], class_id("tomato"), s) == []
    assert confirmed_tracks([apple, ghost], class_id("apple"), s) == [apple]
    assert confirmed_tracks([apple, apart], class_id("tomato"), s) == [apart]  # a real tomato beside it counts


@pytest.mark.parametrize("gap", [0.06, 0.1])
def test_close_and_far_side_views_neither_double_an_object_nor_merge_two_neighbours(gap: float) -> None:
    from services.manipulation.look import look_plan
    from services.manipulation.scan_poses import scan_configuration
    from services.planner.layout import HomeLayout
    from world.robot import ARM_TUCK

    settings = SimBridgeSettings()
    scene = load_scene(settings.scene_file)
    table = scene.receptacle("table_top")
    cx, cy, z = table.center[0], table.center[1], table.bottom
    objects = (obj("spoon", 0, "table_top", "table top", cx - gap / 2, cy + 0.15, z),  # neighbours `gap` apart
               obj("spoon", 1, "table_top", "table top", cx + gap / 2, cy + 0.15, z),
               obj("plate", 0, "table_top", "table top", cx + 0.3, cy - 0.15, z))
    core = SimCore(settings, scene, Arrangement(scene_name=scene.name, seed=0, objects=objects))
    m, layout = SemanticMap(ROOM_GRID, C), HomeLayout(scene)
    spoons, plates = class_id("spoon"), class_id("plate")
    vp = layout.viewpoints["table_top"]
    core.sim.robot.set_arm_positions(scan_configuration(vp.scan))
    observe(core, m, vp.pose)  # the viewpoint's scan, from afar
    assert (m.count(spoons), m.count(plates)) == (2, 1)
    near = layout.look_pose("table_top")
    core.sim.robot.set_arm_positions(look_plan(scene, "table_top", near, np.array(ARM_TUCK)).q)
    observe(core, m, near)  # the closer look: larger, shifted boxes of the same objects
    assert (m.count(spoons), m.count(plates)) == (2, 1)
    core.sim.robot.set_arm_positions(scan_configuration("over"))
    observe(core, m, (cx, cy - 1.25, math.pi / 2))  # from the table's other side
    assert (m.count(spoons), m.count(plates)) == (2, 1)
    assert len(m.tracks(spoons, confirmed=False)) == 2 and len(m.tracks(plates, confirmed=False)) == 1
