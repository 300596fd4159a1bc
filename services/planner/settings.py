"""Settings of the planner service."""

from __future__ import annotations

from pydantic_settings import SettingsConfigDict

from iqa.settings import ServiceSettings


class PlannerSettings(ServiceSettings):
    """Typed settings of the planner service (env prefix IQA_PLANNER_)."""

    model_config = SettingsConfigDict(env_prefix="IQA_PLANNER_", env_nested_delimiter="__", extra="forbid")
