"""Settings of the mapping service."""

from __future__ import annotations

from pydantic_settings import SettingsConfigDict

from iqa.settings import ServiceSettings


class MappingSettings(ServiceSettings):
    """Typed settings of the mapping service (env prefix IQA_MAPPING_)."""

    model_config = SettingsConfigDict(env_prefix="IQA_MAPPING_", env_nested_delimiter="__", extra="forbid")
