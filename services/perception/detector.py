"""The detector interface shared by the perception node and the fast path, and the factory from settings."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from services.perception.detection import Detection
from services.perception.oracle import oracle_detections
from services.perception.settings import PerceptionSettings


@dataclass(frozen=True)
class CameraImages:
    """One camera frame's images: color (H,W,3) uint8, z-depth (H,W) metres, instance labels (H,W) or None."""

    color: np.ndarray | None
    depth: np.ndarray
    labels: np.ndarray | None = None


class Detector(Protocol):
    """Anything that turns a camera frame into detections in the map frame."""

    name: str
    images: frozenset[str]  # which of "color", "depth", "labels" it reads

    def detect(self, frame: CameraImages, K: np.ndarray, T_map_optical: np.ndarray) -> list[Detection]:
        """Detections of one frame."""
        ...


class OracleDetector:
    """The oracle: perfect detections from the simulator's instance labels."""

    name = "oracle"
    images = frozenset({"labels", "depth"})

    def __init__(self, min_pixels: int = 4) -> None:
        self.min_pixels = min_pixels

    def detect(self, frame: CameraImages, K: np.ndarray, T_map_optical: np.ndarray) -> list[Detection]:
        """Detections of every labelled instance with enough depth pixels."""
        if frame.labels is None:
            raise ValueError("the oracle detector needs the camera's label image")
        return oracle_detections(frame.labels, frame.depth, K, T_map_optical, self.min_pixels)


def make_detector(settings: PerceptionSettings) -> Detector:
    """The detector the settings name."""
    if settings.detector == "oracle":
        return OracleDetector(settings.min_pixels)
    if settings.detector == "learned":
        from services.perception.learned.detector import LearnedDetector

        return LearnedDetector.load(settings.weights, score_threshold=settings.score_threshold,
                                    min_pixels=settings.min_pixels, threads=settings.threads,
                                    max_oversize=settings.max_oversize, bf16=settings.bf16)
    raise ValueError(f"unknown detector {settings.detector!r}")
