"""Settings of the perception service."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field
from pydantic_settings import SettingsConfigDict

from bus.settings import ServiceSettings
from services.perception.learned.weights import DEFAULT_WEIGHTS


class DetectorSettings(BaseModel):
    """What make_detector reads: which detector, its weights and its thresholds.

    A plain model: building it reads no environment. PerceptionSettings inherits these fields, so each keeps
    its env name there (IQA_PERCEPTION_DETECTOR) and its YAML key.
    """

    model_config = ConfigDict(extra="forbid")
    detector: Literal["learned", "oracle"] = Field(
        "learned", description="learned: the trained network on color and depth; oracle: the camera's instance labels")
    weights: Path = Field(DEFAULT_WEIGHTS, description="the learned detector's weights file")
    score_threshold: float = Field(0.35, gt=0, lt=1, description="smallest score of a learned detection")
    threads: int = Field(1, ge=1, description="torch threads of the learned detector")
    bf16: bool = Field(False, description="run the learned detector's network in bfloat16 (faster on CPUs "
                       "that compute in it; detections differ by its rounding: docs/detector.md)")
    min_pixels: int = Field(4, ge=1, description="smallest detection (pixels with depth, counted as on a "
                            "160x120 frame: scaled with the camera's resolution)")
    max_oversize: float = Field(1.25, ge=0, description="a learned object detection whose depth spans more than "
                                "this many times what its class can span across (a round one's diameter, a box's "
                                "footprint diagonal) or up (plus 2 cm) is dropped "
                                "(0: never)")

    def core(self) -> DetectorSettings:
        """A plain DetectorSettings copy of the detector's fields, without the node's.

        The node passes this, not its service settings, so the detector gets the same plain model in the running
        stack as in the in-process path (bench, replay, tests), which builds DetectorSettings directly: a
        detector reaching for a node field fails alike in both, and a detector never holds a BaseSettings. The
        copy is made once.
        """
        return DetectorSettings.model_validate(self.model_dump(include=set(DetectorSettings.model_fields)))


class PerceptionSettings(ServiceSettings, DetectorSettings):
    """Typed settings of the perception service (env prefix IQA_PERCEPTION_): the detector's and the node's."""

    model_config = SettingsConfigDict(env_prefix="IQA_PERCEPTION_", env_nested_delimiter="__", extra="forbid")
    pending_frames: int = Field(20, ge=1, description="frames kept while waiting for their pose")
