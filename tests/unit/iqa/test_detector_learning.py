"""The learned detector's pieces: targets, AP, the frame store, and a short training run whose loss falls."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from torch.nn import functional as F

from iqa.training.evaluate import average_precision, match_frame, size_bin
from iqa.training.frames import FrameSettings, look_at, render_home
from iqa.training.loss import detection_loss
from iqa.training.store import FrameArrays, FramesError, generate_frames, load_frames, load_manifest
from iqa.training.targets import cell_targets, ground_truth
from iqa.training.train import TrainSettings, _initialise, batch_tensors, prepare, train, training_step
from services.perception.learned.decode import BoxPrediction, decode, nms, peaks
from services.perception.learned.detector import LearnedDetector, components, largest_component, pixel_classes
from services.perception.learned.inference import inference_copy
from services.perception.learned.model import STRIDE, DetectorNet, ModelConfig, padded_size
from services.perception.learned.weights import WeightsError, load_weights, save_weights
from services.sim_bridge.settings import SimBridgeSettings
from world.kitchen import generate_kitchen
from world.vocabulary import LABEL_STRIDE, RECEPTACLE_IDS, class_id, encode_label

torch.set_num_threads(1)  # the other test worker has the other core: two threads each would fight over it

TINY = FrameSettings(frames=12, frames_per_arrangement=6)


@pytest.fixture(scope="module")
def tiny_frames(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A frame set of 2 training homes and 1 validation home, 12 frames each."""
    root = tmp_path_factory.mktemp("frames")
    generate_frames(root, seed=3, train_homes=2, val_homes=1, settings=TINY, workers=1)
    return root


@pytest.mark.parametrize("stride", [2, 4])
def test_ground_truth_and_cell_targets(stride: int) -> None:
    labels = np.zeros((120, 160), dtype=np.uint16)
    labels[40:60, 20:60] = encode_label(class_id("apple"), 1)
    labels[80:82, 100:103] = encode_label(class_id("egg"), 1)
    labels[0:10, :] = encode_label(class_id("fridge"), 0)  # receptacles are not boxes
    gt = ground_truth(labels)
    assert sorted(gt.classes.tolist()) == [class_id("egg") - 1, class_id("apple") - 1]
    apple = list(gt.classes).index(class_id("apple") - 1)
    assert gt.boxes[apple].tolist() == [20, 40, 60, 60] and gt.pixels[apple] == 800
    cls, box = cell_targets(gt, (128, 160), stride)
    assert cls.shape == (128 // stride, 160 // stride)
    pos = np.argwhere(cls == class_id("apple") - 1)
    assert len(pos) > 4
    centers = (pos + 0.5) * stride  # rows (v), cols (u)
    assert np.all((centers[:, 0] > 40) & (centers[:, 0] < 60) & (centers[:, 1] > 20) & (centers[:, 1] < 60))
    assert np.all(box[cls == class_id("apple") - 1] == [20, 40, 60, 60])
    assert (cls == class_id("egg") - 1).sum() == 1  # a tiny box still owns its center cell


def test_average_precision_and_matching() -> None:
    assert average_precision(np.array([0.9, 0.8]), np.array([True, True]), 2) == pytest.approx(1.0)
    assert average_precision(np.array([0.9, 0.8]), np.array([False, True]), 1) == pytest.approx(0.5)
    assert average_precision(np.array([0.9]), np.array([True]), 2) == pytest.approx(0.5)
    classes = np.array([0, 0])
    boxes = np.array([[0, 0, 10, 10], [50, 50, 52, 52]], dtype=np.float32)
    difficult = np.array([False, True])
    preds = [BoxPrediction(0, 0.9, (0, 0, 10, 10)), BoxPrediction(0, 0.8, (0, 0, 10, 11)),
             BoxPrediction(0, 0.7, (50, 50, 52, 52)), BoxPrediction(1, 0.6, (0, 0, 10, 10))]
    rows, taken_score = match_frame(preds, classes, boxes, difficult, 0.5)
    # the duplicate is a false alarm, the match of a difficult instance is dropped, the wrong class misses
    assert rows == [(0, 0.9, True), (0, 0.8, False), (1, 0.6, False)]
    assert taken_score.tolist() == [0.9, 0.0]
    assert [size_bin(n) for n in (12, 23, 24, 47, 48, 5000)] == ["12-23", "12-23", "24-47", "24-47", "48+", "48+"]
    # in a size bin: a match of an instance of another size is dropped, so is an unmatched box of another size
    rows, _ = match_frame(preds, classes, boxes, difficult, 0.5, counts_unmatched=lambda p: p.score > 0.7)
    assert rows == [(0, 0.9, True), (0, 0.8, False)]


@pytest.mark.parametrize("stride", [2, 4])
def test_decode_and_nms(stride: int) -> None:
    logits = torch.full((13, 8, 10), -10.0)
    logits[4, 3, 5] = 5.0  # one confident peak
    logits[4, 3, 6] = 4.0  # its neighbour is no peak
    dist = torch.full((4, 8, 10), 6.0)
    out = decode(logits, dist, (8 * stride, 10 * stride), stride, 0.3)
    assert len(out) == 1 and out[0].cls == 4
    assert out[0].box == pytest.approx(((5.5 * stride) - 6, (3.5 * stride) - 6, (5.5 * stride) + 6, (3.5 * stride) + 6))
    boxes = np.array([[0, 0, 10, 10], [1, 1, 10, 10], [20, 20, 30, 30]], dtype=float)
    assert nms(boxes, np.array([0.5, 0.9, 0.4]), 0.5) == [1, 2]


def test_peaks_are_the_maxima_of_their_neighbourhood() -> None:
    scores = torch.rand(13, 16, 20, generator=torch.Generator().manual_seed(0))
    scores[2, 0, 0] = 2.0  # a corner peak: the border never wins
    expected = scores == F.max_pool2d(scores[None], 3, 1, 1)[0]
    assert torch.equal(peaks(scores), expected) and bool(peaks(scores)[2, 0, 0])


@pytest.mark.parametrize("kept", [1, 3, 21])
def test_pixel_classes_equal_the_argmax_of_all_classes_upsampled(kept: int) -> None:
    g = torch.Generator().manual_seed(kept)
    logits = torch.full((21, 30, 40), -30.0)
    logits[:kept] = 4.0 * torch.randn(kept, 30, 40, generator=g)  # the rest never reaches 1/21
    probs = logits.softmax(0)
    score, cls = F.interpolate(probs[None], scale_factor=8.0, mode="bilinear", align_corners=False)[0].max(0)
    got_cls, got_score = pixel_classes(probs, 8, (235, 317))
    assert got_cls.shape == (235, 317) and got_cls.dtype == np.uint8
    assert np.array_equal(got_cls, cls[:235, :317].numpy().astype(np.uint8))
    assert np.allclose(got_score, score[:235, :317].numpy(), atol=1e-6)


def test_the_inference_copy_gives_the_network_outputs() -> None:
    torch.manual_seed(0)
    net = DetectorNet(ModelConfig(width=8, stride=2, input_scale=2))
    net.train()
    net(torch.randn(2, 4, 64, 64))  # batch-norm statistics away from their start
    net.eval()
    fast = inference_copy(net)
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in fast.modules())
    x = torch.randn(1, 4, 96, 128)
    with torch.inference_mode():
        for a, b in zip(net(x), fast(x), strict=True):
            assert torch.allclose(a, b, atol=1e-4)


def test_frame_store_round_trip_and_errors(tiny_frames: Path, tmp_path: Path) -> None:
    m = load_manifest(tiny_frames)
    assert [s.split for s in m.shards] == ["train", "train", "val"]
    train_set = load_frames(tiny_frames, "train")
    camera = SimBridgeSettings().camera
    assert train_set.color.shape == (24, camera.height, camera.width, 3) and train_set.labels.dtype == np.uint16
    assert np.isnan(train_set.depth).any() or np.nanmax(train_set.depth) < 65.0
    again = tmp_path / "again"
    generate_frames(again, seed=3, train_homes=2, val_homes=1, settings=TINY, workers=1)
    assert load_manifest(again).fingerprint() == m.fingerprint()  # same seed, same frames
    shard = again / m.shards[0].path
    shard.write_bytes(shard.read_bytes()[:-10])
    with pytest.raises(FramesError, match="SHA-256"):
        load_frames(again, "train")
    (again / "manifest.json").write_text(json.dumps({"format": "memorial-iqa/detector-frames", "version": 99}))
    with pytest.raises(FramesError, match="version"):
        load_manifest(again)
    with pytest.raises(FramesError, match="no frame set"):
        load_manifest(tmp_path / "nowhere")


def test_flip_keeps_boxes_on_their_pixels(tiny_frames: Path) -> None:
    data = prepare(load_frames(tiny_frames, "train"), ModelConfig(stride=STRIDE))
    s = replace(TrainSettings(), flip=True, photometric=0.0)
    idx = np.arange(len(data))
    rng = np.random.default_rng(0)
    x, cls, box, pix = batch_tensors(data, idx, rng, s)
    flipped = 0
    for i in idx:
        if torch.equal(pix[i], torch.from_numpy(data.pixels[i])):
            continue
        flipped += 1
        for r, c in np.argwhere(cls[i].numpy() >= 0):
            u0, v0, u1, v1 = box[i, r, c].tolist()
            k = int(cls[i, r, c]) + 1
            assert (pix[i, int(v0):int(v1), int(u0):int(u1)] == k).any()
    assert flipped > 0


# bfloat16 (the recipe's default, five times slower than float32 on this CPU) at the coarser stride; the finer
# stride and the input scales in float32 (the shapes do not depend on the dtype)
@pytest.mark.slow
@pytest.mark.parametrize(("stride", "input_scale", "bf16"), [(4, 1, True), (2, 1, False), (2, 2, False)])
def test_a_few_steps_lower_the_loss(tiny_frames: Path, stride: int, input_scale: int, bf16: bool) -> None:
    torch.manual_seed(0)
    config = ModelConfig(width=8, stride=stride, input_scale=input_scale)
    data = prepare(load_frames(tiny_frames, "train"), config)
    net = DetectorNet(config)
    opt = torch.optim.AdamW(net.parameters(), lr=3e-3)
    s = replace(TrainSettings(), flip=False, photometric=0.0, bf16=bf16)
    batch = batch_tensors(data, np.arange(8), np.random.default_rng(0), s)
    hp, wp = padded_size(*data.frames.depth.shape[1:], config.input_multiple)
    assert net(batch[0])[0].shape[-2:] == (hp // config.head_stride, wp // config.head_stride)
    losses = [float(training_step(net, opt, batch, s)["total"].detach()) for _ in range(15)]
    assert np.mean(losses[-5:]) < 0.75 * np.mean(losses[:5])  # 0.61-0.64 here


def test_the_bfloat16_forward_pass_is_close_to_the_float32_one(tiny_frames: Path) -> None:
    torch.manual_seed(0)
    config = ModelConfig(width=8, stride=2)
    data = prepare(load_frames(tiny_frames, "train"), config)
    net = DetectorNet(config).eval()
    x = batch_tensors(data, np.arange(4), np.random.default_rng(0), replace(TrainSettings(), flip=False))[0]
    with torch.no_grad():
        full = net(x)
        with torch.autocast("cpu", dtype=torch.bfloat16):
            half = net(x)
    for f, h in zip(full, half, strict=True):
        assert h.dtype == torch.bfloat16
        assert not torch.equal(f, h.float())
        assert torch.allclose(f, h.float(), rtol=0.05, atol=0.05 * float(f.abs().max()))


@pytest.mark.slow
def test_training_resumes_where_an_unbroken_run_ends(tiny_frames: Path, tmp_path: Path) -> None:
    # the training command: a run stopped after its first epoch and resumed ends where an unbroken run ends
    s = TrainSettings(epochs=2, batch=8, warmup_steps=2, width=8, threads=1)
    train(tiny_frames, tmp_path / "whole", s)

    def stop(row: dict[str, float]) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(tiny_frames, tmp_path / "broken", s, on_epoch=stop)
    train(tiny_frames, tmp_path / "broken", s, resume=True)
    whole = torch.load(tmp_path / "whole" / "checkpoint.pt", weights_only=False)
    broken = torch.load(tmp_path / "broken" / "checkpoint.pt", weights_only=False)
    assert broken["state"]["epoch"] == 2 and len(broken["state"]["history"]) == 2
    assert [r["val_map50"] is None for r in broken["state"]["history"]] == [True, False]  # every 2nd and the last
    for k, v in whole["model"].items():
        assert torch.allclose(v.float(), broken["model"][k].float(), atol=1e-5), k
    with pytest.raises(ValueError, match="other settings"):
        train(tiny_frames, tmp_path / "broken", replace(s, lr=1e-3), resume=True)


@pytest.mark.slow
def test_the_kept_weights_are_the_moving_average_and_resume_with_it(tiny_frames: Path, tmp_path: Path) -> None:
    # with ema set, the weights validated and kept are the average, not the last step's; a resumed run keeps
    # averaging where the unbroken run did
    s = TrainSettings(epochs=2, batch=8, warmup_steps=2, width=8, threads=1, ema=0.9, val_every=1)
    train(tiny_frames, tmp_path / "whole", s)
    blob = torch.load(tmp_path / "whole" / "checkpoint.pt", weights_only=False)
    averaged = {k.removeprefix("module."): v for k, v in blob["average"].items() if k.startswith("module.")}
    assert set(averaged) == set(blob["model"])
    differ = [k for k, v in blob["model"].items() if v.is_floating_point() and not torch.allclose(v, averaged[k])]
    assert differ, "the average equals the last weights"

    def stop(row: dict[str, float]) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(tiny_frames, tmp_path / "broken", s, on_epoch=stop)
    first = torch.load(tmp_path / "broken" / "checkpoint.pt", weights_only=False)
    kept = load_weights(tmp_path / "broken" / "detector.pt")[0].state_dict()
    for k, v in kept.items():
        stored = first["average"]["module." + k]
        assert torch.equal(v, stored.half().to(v.dtype) if stored.is_floating_point() else stored), k  # fp16
    assert any(not torch.allclose(kept[k], first["model"][k]) for k in kept if kept[k].is_floating_point())
    train(tiny_frames, tmp_path / "broken", s, resume=True)
    broken = torch.load(tmp_path / "broken" / "checkpoint.pt", weights_only=False)["average"]
    for k, v in blob["average"].items():
        assert torch.allclose(v.float(), broken[k].float(), atol=1e-5), k


def test_weights_carry_provenance_and_reject_garbage(tmp_path: Path) -> None:
    net = DetectorNet(ModelConfig(width=8, stride=2))
    save_weights(tmp_path / "w.pt", net, {"frames": "abc"})
    loaded, prov = load_weights(tmp_path / "w.pt")
    assert prov == {"frames": "abc"} and loaded.config.width == 8 and loaded.config.stride == 2
    with pytest.raises(ValueError, match="head stride"):
        ModelConfig(stride=8)
    (tmp_path / "bad.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(WeightsError, match="not a weights file"):
        load_weights(tmp_path / "bad.pt")
    with pytest.raises(WeightsError, match="no detector weights"):
        load_weights(tmp_path / "missing.pt")


def test_training_may_start_from_earlier_weights(tiny_frames: Path, tmp_path: Path) -> None:
    # fine-tuning: with a zero learning rate the run keeps the weights it started from, and says so
    start = DetectorNet(ModelConfig(width=8, stride=4))
    save_weights(tmp_path / "start.pt", start, {"frames": "abc", "val_map50": 0.5, "epoch": 3})
    s = TrainSettings(epochs=1, batch=8, warmup_steps=2, width=8, threads=1, lr=0.0, init=str(tmp_path / "start.pt"))
    best = train(tiny_frames, tmp_path / "tuned", s)
    loaded, _ = load_weights(tmp_path / "start.pt")
    after = torch.load(tmp_path / "tuned" / "checkpoint.pt", weights_only=False)["model"]
    for k, v in loaded.state_dict().items():
        if v.is_floating_point() and "running" not in k:
            assert torch.allclose(v, after[k].float(), atol=1e-3), k
    assert load_weights(best)[1]["init"]["frames"] == "abc"
    with pytest.raises(ValueError, match="width and stride"):
        train(tiny_frames, tmp_path / "other", replace(s, stride=2))


def test_a_finer_camera_starts_from_weights_without_the_pre_stem(tiny_frames: Path, tmp_path: Path) -> None:
    # the trunk and heads carry over; the new pre-stem and the stem it feeds start fresh, and say so
    start = DetectorNet(ModelConfig(width=8, stride=2))
    save_weights(tmp_path / "start.pt", start, {"frames": "abc"})
    s = TrainSettings(epochs=1, batch=8, warmup_steps=2, width=8, stride=2, input_scale=2, threads=1, lr=0.0,
                      init=str(tmp_path / "start.pt"))
    best = train(tiny_frames, tmp_path / "fine", s)
    loaded, provenance = load_weights(best)
    assert loaded.config.input_scale == 2 and provenance["init"]["new_layers"] == ["pre", "stem"]
    before = start.state_dict()
    for k, v in loaded.state_dict().items():
        if k.startswith(("stage8.", "cls.", "box.")) and v.is_floating_point() and "running" not in k:
            assert torch.allclose(before[k], v.float(), atol=1e-2), k
    assert loaded.pre[0].weight.shape == (8, 4, 3, 3) and loaded.stem[0].weight.shape == (8, 8, 3, 3)


def test_detail_features_and_deeper_heads_grow_from_trained_weights(tmp_path: Path) -> None:
    # the grown network computes what the weights it starts from computed, then learns in its new layers
    torch.manual_seed(0)
    start = DetectorNet(ModelConfig(width=8, stride=2, input_scale=2))
    for p in start.parameters():
        p.data.normal_(0.0, 0.2)
    save_weights(tmp_path / "start.pt", start, {"frames": "abc"})
    grown = DetectorNet(ModelConfig(width=8, stride=2, input_scale=2, detail=True, head_depth=2))
    origin = _initialise(grown, str(tmp_path / "start.pt"))
    assert origin["new_layers"] == ["box.r1", "cls.r1"] and origin["grown_layers"] == ["top2"]
    assert grown.top2.split[0].weight.shape[1] == 2 * start.top2.split[0].weight.shape[1]
    x = torch.randn(2, 4, 64, 64)
    with torch.inference_mode():
        for a, b in zip(load_weights(tmp_path / "start.pt")[0](x), grown.eval()(x), strict=True):
            assert torch.allclose(a, b, atol=1e-5)
    grown.train()
    scores, _, _ = grown(x)
    scores.sum().backward()
    assert grown.cls.r1.body[1].weight.grad.abs().sum() > 0  # the new layer is not stuck at the identity
    with pytest.raises(ValueError, match="detail features need"):
        ModelConfig(stride=4, input_scale=2, detail=True)
    with pytest.raises(ValueError, match="head depth"):
        ModelConfig(head_depth=0)


def test_weights_refuse_frames_of_another_camera() -> None:
    det = LearnedDetector(DetectorNet(ModelConfig(width=8, input_scale=2)).eval(), {"frame_size": [240, 320]})
    with pytest.raises(ValueError, match="trained on 320x240 frames, not 160x120"):
        det.predict(np.zeros((120, 160, 3), np.uint8), np.ones((120, 160), np.float32))
    pred = det.predict(np.zeros((240, 320, 3), np.uint8), np.ones((240, 320), np.float32))
    assert pred.pixel_class.shape == (240, 320)


def test_components_are_the_connected_parts_with_their_windows() -> None:
    mask = np.zeros((240, 320), dtype=bool)
    mask[100:110, 200:205] = True  # 50 pixels
    mask[120:122, 210:212] = True  # 4 pixels, apart from the first
    mask[110, 205] = True  # touches the first part diagonally: 8-connected to it
    parts = components(mask, 5)
    assert len(parts) == 1
    (rows, cols), part = parts[0]
    assert (rows.start, rows.stop, cols.start, cols.stop) == (100, 111, 200, 206) and part.shape == (11, 6)
    assert int(part.sum()) == 51 and part[10, 5] and np.array_equal(mask[rows, cols] & part, part)
    assert sorted(int(p.sum()) for _, p in components(mask, 1)) == [4, 51]
    assert components(np.zeros_like(mask), 1) == []
    biggest = largest_component(mask)
    assert biggest.shape == mask.shape and int(biggest.sum()) == 51 and not biggest[120, 210]


def test_subsampled_frames_are_a_coarser_camera_of_the_same_scene() -> None:
    labels = np.zeros((4, 240, 320), dtype=np.uint16)
    labels[:, 100:140, 60:80] = encode_label(class_id("mug"), 1)
    frames = FrameArrays(np.zeros((4, 240, 320, 3), np.uint8), np.ones((4, 240, 320), np.float32), labels)
    coarse = frames.subsampled(2)
    assert coarse.color.shape == (4, 120, 160, 3) and coarse.depth.shape == (4, 120, 160)
    assert int((coarse.labels[0] > 0).sum()) == 20 * 10 and frames.subsampled(1) is frames


def _plain(color: np.ndarray) -> bool:
    """Whether a frame has the simulator's own appearance: flat-shaded faces, few distinct colors (no noise)."""
    return len(np.unique(color.reshape(-1, 3), axis=0)) < 2000


@pytest.mark.slow
def test_a_share_of_the_training_frames_keeps_the_simulators_appearance(tmp_path: Path) -> None:
    from iqa.training.frames import render_home
    from world.scene import load_scene

    scene = load_scene(SimBridgeSettings().scene_file)
    few = replace(TINY, frames=8, frames_per_arrangement=8, close_view_share=0.0)  # a close view of a bare
    # surface has few colors even when varied
    assert not any(_plain(f.color) for f in render_home(scene, 5, few))
    assert all(_plain(f.color) for f in render_home(scene, 5, replace(few, sim_share=1.0)))
    mixed = [_plain(f.color) for f in render_home(scene, 5, replace(few, sim_share=0.5))]
    assert 0 < sum(mixed) < len(mixed)
    generate_frames(tmp_path, seed=3, train_homes=1, val_homes=1, settings=replace(few, sim_share=1.0), workers=1)
    assert all(_plain(c) for c in load_frames(tmp_path, "train").color)
    assert not any(_plain(c) for c in load_frames(tmp_path, "val").color)  # validation stays varied


def test_iou_aware_scores_ask_less_of_a_badly_placed_box() -> None:
    """With IoU-aware targets a cell whose box fits its object poorly is asked for a lower score: a sure
    score costs more there than a middling one, and the plain loss asks for a sure score everywhere."""
    stride, gh, gw = 4, 4, 4
    cell_cls = torch.full((1, gh, gw), -1, dtype=torch.long)
    cell_cls[0, 1, 1] = 2
    cell_box = torch.zeros((1, gh, gw, 4))
    cell_box[0, 1, 1] = torch.tensor([0.0, 0.0, 12.0, 12.0])  # the cell center (6, 6) sits in its middle
    pixels = torch.zeros((1, gh * stride, gw * stride), dtype=torch.uint8)
    seg = torch.zeros((1, 21, gh, gw))
    distances = torch.full((1, 4, gh, gw), 3.0)  # a 6 x 6 box around the center: IoU 0.25 with the true box

    def cls_loss(score: float, iou_aware: bool) -> float:
        logits = torch.full((1, 13, gh, gw), -9.0)
        logits[0, 2, 1, 1] = float(np.log(score / (1 - score)))
        return float(detection_loss((logits, distances, seg), cell_cls, cell_box, pixels, iou_aware)["cls"])

    assert cls_loss(0.99, True) > cls_loss(0.25, True)
    assert cls_loss(0.99, False) < cls_loss(0.25, False)


def test_the_focal_loss_with_hard_targets_is_the_textbook_one() -> None:
    from iqa.training.loss import FOCAL_ALPHA, FOCAL_GAMMA, focal_loss

    logits = torch.linspace(-4.0, 4.0, 12).reshape(3, 4)
    targets = (torch.arange(12).reshape(3, 4) % 3 == 0).float()
    p = torch.sigmoid(logits)
    p_t = p * targets + (1 - p) * (1 - targets)
    alpha = FOCAL_ALPHA * targets + (1 - FOCAL_ALPHA) * (1 - targets)
    textbook = (-alpha * (1 - p_t) ** FOCAL_GAMMA * torch.log(p_t)).sum()
    assert float(focal_loss(logits, targets)) == pytest.approx(float(textbook), rel=1e-5)


@pytest.mark.slow
def test_the_training_command_defaults_to_the_one_hour_recipe(tiny_frames: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    base = [sys.executable, "-m", "iqa.cli", "train", "detector", "--frames", str(tiny_frames), "--out", str(out),
            "--epochs", "1"]
    done = subprocess.run(base + ["--batch", "8", "--threads", "1"], capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr
    net, provenance = load_weights(out / "detector.pt")
    s = provenance["train"]
    assert (s["iou_aware"], s["head_depth"], s["ema"], s["bf16"], s["stride"], s["lr"]) == (True, 3, 0.998, True, 2,
                                                                                          6e-3)
    assert net.config.detail == (net.config.input_scale == 2)
    bad = subprocess.run(base + ["--stride", "4", "--detail"], capture_output=True, text=True, timeout=240)
    assert bad.returncode != 0 and "detail features need" in bad.stderr + bad.stdout
    scored = subprocess.run([sys.executable, "-m", "iqa.cli", "eval", "detector", "--weights", str(out / "detector.pt"),
                             "--frames", str(tiny_frames), "--bf16", "--json"], capture_output=True, text=True,
                            timeout=240)
    assert scored.returncode == 0, scored.stderr
    report = json.loads(scored.stdout)
    assert report["extra"]["bf16"] is True and 0.0 <= report["map50"] <= 1.0 and report["frames"] == 12


def test_look_at_points_the_optical_axis_with_the_horizon_level() -> None:
    axis = np.array([1.0, 1.0, -1.0]) / np.sqrt(3.0)
    T = look_at(np.array([0.5, 0.2, 1.2]), axis)
    R = T[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
    assert np.allclose(R[:, 2], axis) and np.isclose(R[2, 0], 0.0)  # x (right) level
    assert R[2, 1] < 0.0  # y (down) points down
    assert np.allclose(look_at(np.zeros(3), axis, 0.3)[:3, 2], axis)  # roll turns about the axis


def _largest_object(labels: np.ndarray) -> int:
    """Pixels of the largest object instance in a label image."""
    ids, counts = np.unique(labels, return_counts=True)
    objects = [(i // LABEL_STRIDE) not in RECEPTACLE_IDS and i // LABEL_STRIDE > 0 for i in ids]
    return int(counts[objects].max()) if any(objects) else 0


def test_close_views_show_their_objects_larger() -> None:
    scene = generate_kitchen(5, "close")
    settings = FrameSettings(frames=6, frames_per_arrangement=6, varied=False)
    far = [_largest_object(f.labels) for f in render_home(scene, 1, replace(settings, close_view_share=0.0))]
    near = [_largest_object(f.labels) for f in render_home(scene, 1, replace(settings, close_view_share=1.0))]
    assert min(near) > 0  # every close view sees an object
    assert np.median(near) > 3 * np.median(far)
