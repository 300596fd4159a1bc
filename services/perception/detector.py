"""The oracle detector and the factory of the detector the settings name."""

from __future__ import annotations

import numpy as np

from services.perception.oracle import oracle_detections
from services.perception.settings import DetectorSettings
from world.detection import CameraImages, Detection, Detector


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


def make_detector(settings: DetectorSettings) -> Detector:
    """The detector the settings name (a DetectorSettings; PerceptionSettings is one too)."""
    if settings.detector == "oracle":
        return OracleDetector(settings.min_pixels)
    if settings.detector == "learned":
        from services.perception.learned.detector import LearnedDetector

        return LearnedDetector.load(settings.weights, score_threshold=settings.score_threshold,
                                    min_pixels=settings.min_pixels, threads=settings.threads,
                                    max_oversize=settings.max_oversize, bf16=settings.bf16)
    raise ValueError(f"unknown detector {settings.detector!r}")
