"""`iqa train detector`, `iqa train place-prior` and `iqa eval detector`: the models' training and evaluation
commands."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Annotated

import typer

from iqa.exits import fail

train_app = typer.Typer(help="Train models on simulated data.", no_args_is_help=True)
eval_app = typer.Typer(help="Evaluate trained models on held-out homes.", no_args_is_help=True)

DEFAULT_FRAMES = Path("data/detector/frames")
SIM_FRAMES = Path("data/detector/frames-sim")
FramesOpt = Annotated[Path, typer.Option(help="frame set folder (made if missing)")]


def _ensure_frames(frames: Path, seed: int, train_homes: int, val_homes: int, per_home: int, workers: int,
                   varied: bool = True, splits: tuple[str, ...] = ("train", "val"), sim_share: float = 0.0,
                   close_views: float | None = None) -> None:
    """Render the frame set unless its manifest exists (`close_views`: None for the frame settings' share)."""
    from iqa.training.frames import FrameSettings
    from iqa.training.store import MANIFEST, generate_frames

    if (frames / MANIFEST).exists():
        return
    typer.echo(f"rendering {' and '.join(splits)} frames ({per_home} per training home) into {frames} ...")
    settings = FrameSettings(frames=per_home, varied=varied, sim_share=sim_share,
                             close_view_share=FrameSettings.close_view_share if close_views is None else close_views)
    m = generate_frames(frames, seed, train_homes, val_homes, settings,
                        val_frames=max(per_home // 2, 1), workers=workers, splits=splits)
    typer.echo(f"frame set {m.fingerprint()}: {sum(s.frames for s in m.shards)} frames")


@train_app.command("detector")
def train_detector(
    frames: FramesOpt = DEFAULT_FRAMES,
    out: Annotated[Path, typer.Option(help="run folder: checkpoint, history, best weights")] = Path("runs/detector"),
    epochs: Annotated[int, typer.Option(min=1)] = 13,
    batch: Annotated[int, typer.Option(min=1)] = 32,
    seed: Annotated[int, typer.Option(help="seed of the frames and the training")] = 0,
    resume: Annotated[bool, typer.Option(help="continue the run in --out from its last epoch")] = False,
    train_homes: Annotated[int, typer.Option(min=1, help="homes rendered for training (if frames are made)")] = 25,
    val_homes: Annotated[int, typer.Option(min=1, help="held-out homes rendered for validation")] = 5,
    frames_per_home: Annotated[int, typer.Option(min=1)] = 400,
    sim_share: Annotated[float, typer.Option(min=0.0, max=1.0, help="share of the training frames rendered as the "
                                             "simulator renders them (if frames are made)")] = 0.5,
    close_views: Annotated[float | None, typer.Option(min=0.0, max=1.0, help="share of the frames close to an "
                                                      "object, as a closer look sees it (if frames are made); "
                                                      "default: the frame settings' (0.25)")] = None,
    max_train_frames: Annotated[int | None, typer.Option(help="use only the first N training frames")] = None,
    threads: Annotated[int, typer.Option(min=1)] = 2,
    stride: Annotated[int, typer.Option(help="grid of the box heads in trunk pixels: 2 (for thin and tiny "
                                             "objects), or 4")] = 2,
    input_scale: Annotated[int | None, typer.Option(help="2: frames at twice the trunk's 160x120 (a stride-2 "
                                                         "pre-stem); default: from the frames' resolution")] = None,
    workers: Annotated[int, typer.Option(min=1, help="processes rendering frames")] = 2,
    iou_aware: Annotated[bool, typer.Option(help="score targets: each positive cell's box IoU with the true box "
                                                "(quality focal loss) instead of 1")] = True,
    detail: Annotated[bool | None, typer.Option(help="the stride-2 grid also takes the pre-stem's features, 2x2 "
                                                     "pixels per cell; default: with input scale 2 and stride 2")
                      ] = None,
    head_depth: Annotated[int, typer.Option(min=1, help="3x3 convolutions per box head branch (the added ones "
                                                        "residual, starting as the identity)")] = 3,
    ema: Annotated[float, typer.Option(min=0.0, max=0.99999, help="decay of a moving average of the weights, "
                                                                  "validated and kept; 0: off")] = 0.998,
    bf16: Annotated[bool, typer.Option(help="the forward pass in bfloat16 (CPU autocast; a step costs half "
                                            "where the CPU has AVX512-BF16), weights and loss in float32")] = True,
    val_every: Annotated[int, typer.Option(min=1, help="validate every N-th epoch and the last")] = 2,
    install: Annotated[bool, typer.Option(help="copy the best weights to the perception service's default")] = False,
    init: Annotated[Path | None, typer.Option(help="weights to start from (fine-tuning)")] = None,
    lr: Annotated[float | None, typer.Option(min=0.0, help="peak learning rate (lower to fine-tune from --init); "
                                                          "default: the training settings'")] = None,
) -> None:
    """Render training frames (if needed) and train the YOLO-style detector; keeps the best validation mAP."""
    import shutil

    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from iqa.training.store import FramesError, load_manifest
    from iqa.training.train import TrainSettings, train
    from services.perception.learned.weights import DEFAULT_WEIGHTS

    _ensure_frames(frames, seed, train_homes, val_homes, frames_per_home, workers, sim_share=sim_share,
                   close_views=close_views)
    if input_scale is None:
        try:
            input_scale = 2 if load_manifest(frames).width >= 320 else 1
        except FramesError as exc:
            fail(str(exc))
    if detail is None:
        detail = (stride, input_scale) == (2, 2)
    s = replace(TrainSettings(), epochs=epochs, batch=batch, seed=seed, threads=threads, stride=stride,
                input_scale=input_scale, max_train_frames=max_train_frames, init=str(init) if init else None,
                lr=TrainSettings.lr if lr is None else lr, iou_aware=iou_aware, detail=detail,
                head_depth=head_depth, ema=ema, bf16=bf16, val_every=val_every)
    columns = (TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
               TimeElapsedColumn(), TimeRemainingColumn())
    try:
        with Progress(*columns) as progress:
            job = progress.add_task("epoch 1", total=epochs)

            def on_step(epoch: int, step: int, steps: int, loss: float) -> None:
                progress.update(job, completed=epoch + step / steps,
                                description=f"epoch {epoch + 1}/{epochs} step {step}/{steps} loss {loss:.3f}")

            def on_epoch(row: dict[str, float | None]) -> None:
                score = "not validated" if row["val_map50"] is None else f"val mAP@0.5 {row['val_map50']:.3f}"
                progress.console.print(f"epoch {row['epoch']}: loss {row['loss']:.3f}, {score} "
                                       f"({row['seconds']:.0f} s)")

            best = train(frames, out, s, resume=resume, on_step=on_step, on_epoch=on_epoch)
    except (FramesError, ValueError) as exc:
        fail(str(exc))
    typer.echo(f"best weights: {best}")
    if install:
        DEFAULT_WEIGHTS.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(best, DEFAULT_WEIGHTS)
        typer.echo(f"installed as {DEFAULT_WEIGHTS}")


@train_app.command("place-prior")
def train_place_prior(
    out: Annotated[Path, typer.Option(help="where to write the prior")] = Path("services/planner/place_prior.json"),
    seed: Annotated[int, typer.Option(help="dataset seed (its training homes only)")] = 0,
) -> None:
    """Fit the planner's place prior on the training homes' tasks: what homes in general hold where."""
    from iqa.evaluation.dataset import generate_dataset
    from iqa.training.place_prior import fit_place_prior

    try:
        prior = fit_place_prior(generate_dataset(seed))
    except ValueError as exc:
        fail(str(exc))
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(prior.model_dump_json(indent=1) + "\n")
    typer.echo(f"place prior of {prior.source['homes']} training homes ({prior.source['tasks']} tasks) in {out}")


@eval_app.command("detector")
def eval_detector(
    weights: Annotated[Path | None, typer.Option(help="weights file (default: the shipped ones)")] = None,
    frames: Annotated[Path | None, typer.Option(help="frame set folder (made if missing; default data/detector/"
                                                     "frames, or frames-sim with --sim-appearance)")] = None,
    split: Annotated[str, typer.Option(help="val (held-out homes) or train")] = "val",
    sim_appearance: Annotated[bool, typer.Option(help="held-out frames as the simulator renders them (its "
                                                      "light, no jitter, texture or noise)")] = False,
    seed: Annotated[int, typer.Option(help="seed of the frames, if they are made")] = 0,
    close_views: Annotated[float, typer.Option(min=0.0, max=1.0, help="share of the frames close to an object, "
                                               "if they are made (the default sets have none)")] = 0.0,
    threads: Annotated[int, typer.Option(min=1, help="torch threads for inference")] = 1,
    bf16: Annotated[bool, typer.Option(help="the network in bfloat16 (perception.bf16)")] = False,
    subsample: Annotated[int, typer.Option(min=1, help="every N-th row and column of the frames: a coarser "
                                                       "camera's view of the same scenes (2: 160x120 of 320x240)")] = 1,
    as_json: Annotated[bool, typer.Option("--json", help="print the report as JSON")] = False,
) -> None:
    """mAP@0.5 and per-class AP, precision and recall on held-out homes; pixel-class IoU."""
    from iqa.training.evaluate import evaluate, size_bins
    from iqa.training.store import FramesError, load_frames
    from services.perception.learned.detector import LearnedDetector
    from services.perception.learned.weights import DEFAULT_WEIGHTS, WeightsError

    try:
        det = LearnedDetector.load(weights or DEFAULT_WEIGHTS, threads=threads, bf16=bf16)
        frames = frames or (SIM_FRAMES if sim_appearance else DEFAULT_FRAMES)
        if sim_appearance:
            _ensure_frames(frames, seed, 25, 5, 400, 2, varied=False, splits=("val",), close_views=close_views)
        else:
            _ensure_frames(frames, seed, 25, 5, 400, 2, close_views=close_views)
        data = load_frames(frames, split).subsampled(subsample)
    except (WeightsError, FramesError) as exc:
        fail(str(exc))
    report = evaluate(det.predict, data, det.score_threshold)
    report.extra = {"weights": str(weights or DEFAULT_WEIGHTS), "provenance": det.provenance, "split": split,
                    "frames": str(frames), "subsample": subsample, "bf16": bf16}
    if as_json:
        typer.echo(json.dumps(report.to_dict(), indent=1))
        return
    size = f"{data.depth.shape[2]}x{data.depth.shape[1]}"
    typer.echo(f"{report.frames} {size} frames of {frames} ({split}); instances with >= {report.min_pixels} pixels "
               "(as on a 160x120 frame)")
    typer.echo(f"mAP@0.5 {report.map50:.3f}; inference {report.ms_per_frame:.1f} ms/frame ({threads} thread(s)"
               + (", bfloat16)" if bf16 else ")"))
    typer.echo(f"| class | instances | AP@0.5 | precision | recall (score >= {report.score_threshold:g}) |")
    typer.echo("|---|---|---|---|---|")
    for name, ap in report.ap.items():
        typer.echo(f"| {name} | {report.instances[name]} | {ap:.3f} | {report.precision[name]:.3f} | "
                   f"{report.recall[name]:.3f} |")
    bins = size_bins()
    typer.echo(f"AP@0.5 / recall (score >= {report.score_threshold:g}) by visible pixels (as on a 160x120 frame):")
    typer.echo("| class | " + " | ".join(bins) + " |")
    typer.echo("|---|" + "---|" * len(bins))
    for name in report.ap:
        ap, rec = report.ap_by_size[name], report.recall_by_size[name]
        typer.echo(f"| {name} | " + " | ".join(f"{ap[b]:.2f} / {rec[b]:.2f}" if b in ap and b in rec else "–"
                                              for b in bins) + " |")
    typer.echo("| **mAP** | " + " | ".join(f"{report.map50_by_size[b]:.3f}" for b in bins) + " |")
    typer.echo("pixel-class IoU: " + ", ".join(f"{k} {v:.2f}" for k, v in report.pixel_iou.items()))
