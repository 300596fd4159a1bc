"""Settings of the manipulation service."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field
from pydantic_settings import SettingsConfigDict

from bus.settings import ServiceSettings
from world.scene import DEFAULT_SCENE


class ManipulationSettings(ServiceSettings):
    """Typed settings of the manipulation service (env prefix IQA_MANIPULATION_)."""

    model_config = SettingsConfigDict(env_prefix="IQA_MANIPULATION_", env_nested_delimiter="__", extra="forbid")
    home_file: Path = Field(DEFAULT_SCENE, description="the home's static layout (containers and their hinges)")
    command_timeout: float = Field(120.0, gt=0, description="max wait for one driver command (s)")
