"""Settings of the perception service."""

from __future__ import annotations

from pydantic_settings import SettingsConfigDict

from iqa.settings import ServiceSettings


class PerceptionSettings(ServiceSettings):
    """Typed settings of the perception service (env prefix IQA_PERCEPTION_)."""

    model_config = SettingsConfigDict(env_prefix="IQA_PERCEPTION_", env_nested_delimiter="__", extra="forbid")
