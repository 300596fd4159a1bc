"""The shipped detector weights: they load, carry their provenance, and find objects in a rendered frame."""

from __future__ import annotations

import numpy as np
import pytest

from iqa.training.sources import code_version
from iqa.training.targets import ground_truth
from services.perception.detector import make_detector
from services.perception.learned.detector import Found, LearnedDetector, one_per_object, too_large
from services.perception.learned.weights import DEFAULT_WEIGHTS
from services.perception.oracle import oracle_detections
from services.perception.settings import PerceptionSettings
from services.sim_bridge.core import SimCore
from services.sim_bridge.sensors import render_rgbd
from services.sim_bridge.settings import SimBridgeSettings
from world.arrangement import Arrangement, ObjectInstance
from world.detection import CameraImages, Detection
from world.objects import OBJECT_SHAPES
from world.robot import CAMERA_OPTICAL_FRAME
from world.scene import load_scene
from world.sensors import intrinsics
from world.vocabulary import class_id

# a checkerboard of 0.25 m cells over the default home's table: nothing hides anything from -x
TABLE_OBJECTS = (("container", 2.45, 1.375), ("apple", 2.45, 1.875), ("bowl", 2.8, 1.625), ("mug", 2.8, 2.125))


@pytest.fixture(scope="module")
def table_frame() -> tuple[SimCore, np.ndarray, object]:
    """The default home with four objects on the table, seen from 1.5 m (the robot's camera at rest)."""
    settings = SimBridgeSettings()
    scene = load_scene(settings.scene_file)
    objects = tuple(ObjectInstance(cls=c, instance=0, receptacle="table_top", receptacle_kind="table top",
                                   x=x, y=y, z=0.75) for c, x, y in TABLE_OBJECTS)
    core = SimCore(settings, scene, Arrangement(scene_name=scene.name, seed=0, objects=objects))
    core.sim.robot.set_base_pose(0.9, 1.75, 0.0)
    T = core.sim.robot.frame_pose(CAMERA_OPTICAL_FRAME)
    return core, T, render_rgbd(core.caster, None, T, core.camera_spec)


def test_shipped_weights_are_small_and_tied_to_their_data() -> None:
    assert DEFAULT_WEIGHTS.stat().st_size < 5_000_000
    det = LearnedDetector.load()
    prov = det.provenance
    assert len(prov["frames"]) == 12 and prov["val_map50"] > 0.5 and prov["train"]["seed"] == 0
    if prov["code"] != code_version():
        pytest.skip("the network or its data code changed since these weights were trained: retrain them")


def test_the_close_view_candidate_is_the_shipped_network_fine_tuned_by_todays_frame_code() -> None:
    candidate = DEFAULT_WEIGHTS.with_name("detector-close.pt")
    prov = LearnedDetector.load(candidate).provenance
    assert prov["code"] == code_version() and prov["train"]["init"] and prov["val_map50"] > 0.5
    assert LearnedDetector.load(candidate).net.config == LearnedDetector.load().net.config


@pytest.mark.parametrize("bf16", [False, True], ids=["float32", "bfloat16"])
def test_learned_detector_finds_the_table_objects(table_frame, bf16: bool) -> None:
    core, T, frame = table_frame
    det = make_detector(PerceptionSettings(detector="learned", bf16=bf16))
    assert det.name == "learned" and det.images == {"color", "depth"}
    found = det.detect(CameraImages(frame.color, frame.depth), intrinsics(core.camera_spec), T)
    truth = ground_truth(frame.labels, min_pixels=12)
    boxes = {int(k) + 1: b for k, b in zip(truth.classes, truth.boxes, strict=True)}
    for cls, x, y in TABLE_OBJECTS:
        cid = class_id(cls)
        hits = [d for d in found if d.cls_id == cid]
        assert hits, f"{cls} not detected"
        best = max(hits, key=lambda d: d.score)
        u0, v0, u1, v1 = boxes[cid]
        bu0, bv0, bu1, bv1 = best.box
        iw, ih = max(0, min(u1, bu1) - max(u0, bu0)), max(0, min(v1, bv1) - max(v0, bv0))
        iou = iw * ih / ((u1 - u0) * (v1 - v0) + (bu1 - bu0) * (bv1 - bv0) - iw * ih)
        assert iou >= 0.5, f"{cls}: box IoU {iou:.2f}"
        center = np.array([x, y, 0.75 + OBJECT_SHAPES[cls].height / 2])
        assert np.linalg.norm(np.asarray(best.position) - center) < 0.08, cls
    assert any(d.cls_id == class_id("table top") for d in found)
    seen = {d.cls_id for d in oracle_detections(frame.labels, frame.depth, intrinsics(core.camera_spec), T)}
    ghosts = [d for d in found if d.cls_id not in seen and d.score > 0.6]
    assert not ghosts, f"confident detections of things that are not there: {ghosts}"


def test_learned_detector_refuses_a_frame_without_color(table_frame) -> None:
    core, T, frame = table_frame
    det = LearnedDetector.load()
    with pytest.raises(ValueError, match="color"):
        det.detect(CameraImages(None, frame.depth, frame.labels), intrinsics(core.camera_spec), T)
    with pytest.raises(ValueError, match="differ in size"):
        det.predict(frame.color[:, :100], frame.depth)


def test_a_detection_larger_than_its_class_can_be_is_dropped() -> None:
    lettuce = class_id("lettuce")  # a 16 cm head: at most 16 cm across and high

    def det(extent: tuple[float, float, float]) -> Detection:
        return Detection(lettuce, 0.7, (0, 0, 4, 4), (1.0, 1.0, 0.9), extent, 40)

    assert not too_large(det((0.11, 0.07, 0.12)), 1.25)  # a head seen from the side
    assert not too_large(det((0.16, 0.16, 0.16)), 1.25)  # the most a head can span
    assert too_large(det((0.24, 0.0, 0.02)), 1.25)  # a strip of a counter's front face
    knife = Detection(class_id("knife"), 0.7, (0, 0, 4, 4), (1.0, 1.0, 0.9), (0.15, 0.15, 0.02), 40)
    assert not too_large(knife, 1.25)  # a 20 cm blade turned 45° spans 14 cm along both axes
    assert too_large(det((0.1, 0.1, 0.4)), 1.25)  # a column of something taller
    assert not too_large(det((0.24, 0.0, 0.02)), 0.0)  # check off


def test_two_boxes_nearer_than_two_objects_can_stand_are_one() -> None:
    lettuce, apple = class_id("lettuce"), class_id("apple")

    def det(cls: int, score: float, x: float) -> Found:
        at = int(x * 1000)  # pixels of their own
        return Found(Detection(cls, score, (0, 0, 4, 4), (x, 1.0, 0.9), (0.1, 0.1, 0.1), 40), np.arange(at, at + 40))

    kept = one_per_object([det(lettuce, 0.6, 1.06), det(lettuce, 0.8, 1.0), det(apple, 0.5, 1.02),
                           det(lettuce, 0.7, 1.17)])
    # a head 6 cm from a better one is that one (heads are 16 cm across); one 17 cm away is another head;
    # an apple between them is of another class
    assert sorted((d.cls_id, d.score) for d in kept) == [(lettuce, 0.7), (lettuce, 0.8), (apple, 0.5)]


def test_a_box_on_part_of_a_spoon_is_that_spoon_and_a_spoon_beside_it_is_another() -> None:
    spoon = class_id("spoon")

    def found(score: float, x: float, pixels: np.ndarray) -> Found:
        return Found(Detection(spoon, score, (0, 0, 4, 4), (x, 1.0, 0.9), (0.17, 0.04, 0.02), pixels.size), pixels)

    whole = found(0.8, 1.0, np.arange(100, 300))
    bowl = found(0.6, 1.027, np.arange(220, 300))  # 2.7 cm off the whole's center: farther than spoons' SAME_OBJECT
    beside = found(0.7, 1.06, np.arange(400, 600))  # another spoon 6 cm away, on pixels of its own
    touching = found(0.5, 1.12, np.arange(590, 800))  # and a third sharing a few edge pixels with it
    kept = one_per_object([bowl, whole, beside, touching])
    assert [d.score for d in kept] == [0.8, 0.7, 0.5]
