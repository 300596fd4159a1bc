"""Settings of the manipulation service."""

from __future__ import annotations

from pydantic_settings import SettingsConfigDict

from iqa.settings import ServiceSettings


class ManipulationSettings(ServiceSettings):
    """Typed settings of the manipulation service (env prefix IQA_MANIPULATION_)."""

    model_config = SettingsConfigDict(env_prefix="IQA_MANIPULATION_", env_nested_delimiter="__", extra="forbid")
