"""Detector weights on disk: the state dict with the model config and what produced it (frames, code, training)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from services.perception.learned.model import MODEL_VERSION, DetectorNet, ModelConfig

WEIGHTS_FORMAT = "memorial-iqa/detector-weights"
WEIGHTS_VERSION = 1
DEFAULT_WEIGHTS = Path(__file__).resolve().parent.parent / "weights" / "detector.pt"


class WeightsError(ValueError):
    """Weights that are missing, malformed or made for another network."""


def save_weights(path: str | Path, net: DetectorNet, provenance: dict[str, Any]) -> None:
    """Write weights (float16, to stay small) with the model config and provenance."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: (v.half() if v.is_floating_point() else v) for k, v in net.state_dict().items()}
    tmp = path.with_suffix(".tmp")
    torch.save({"format": WEIGHTS_FORMAT, "version": WEIGHTS_VERSION, "model_version": MODEL_VERSION,
                "config": net.config.to_dict(), "state_dict": state, "provenance": provenance}, tmp)
    tmp.replace(path)


def load_weights(path: str | Path) -> tuple[DetectorNet, dict[str, Any]]:
    """The network (eval mode) and provenance of a weights file; WeightsError on anything wrong."""
    path = Path(path)
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise WeightsError(f"{path}: no detector weights here (train them with `iqa train detector`)") from None
    except Exception as e:  # torch raises many types on a corrupt file
        raise WeightsError(f"{path}: not a weights file: {e}") from None
    if not isinstance(blob, dict) or blob.get("format") != WEIGHTS_FORMAT:
        raise WeightsError(f"{path}: format must be {WEIGHTS_FORMAT!r}")
    if blob.get("version") != WEIGHTS_VERSION or blob.get("model_version") != MODEL_VERSION:
        raise WeightsError(f"{path}: made for model version {blob.get('model_version')}, this code is "
                           f"{MODEL_VERSION}: retrain with `iqa train detector`")
    try:
        net = DetectorNet(ModelConfig(**blob["config"]))
        net.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in blob["state_dict"].items()})
    except (KeyError, TypeError, RuntimeError) as e:
        raise WeightsError(f"{path}: weights do not fit the network: {e}") from None
    return net.eval(), dict(blob.get("provenance", {}))
