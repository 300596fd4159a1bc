"""Settings of the perception service."""

from __future__ import annotations

from typing import Literal

from pydantic import Field
from pydantic_settings import SettingsConfigDict

from iqa.settings import ServiceSettings


class PerceptionSettings(ServiceSettings):
    """Typed settings of the perception service (env prefix IQA_PERCEPTION_)."""

    model_config = SettingsConfigDict(env_prefix="IQA_PERCEPTION_", env_nested_delimiter="__", extra="forbid")
    detector: Literal["oracle"] = Field("oracle", description="oracle: from the camera's instance labels")
    min_pixels: int = Field(4, ge=1, description="smallest detection (pixels with depth)")
    pending_frames: int = Field(20, ge=1, description="frames kept while waiting for their pose")
