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
    laser_period: float = Field(0.1, gt=0, description="scan period of the lasers (s): a door primitive starts "
                                "from the odometry of the last scan before the latest /clock")
    door_file: Path | None = Field(None, description="where the doors the arm left open are kept, so that a "
                                   "restarted service still knows them (`iqa up` puts it in the stack's folder)")
    joint_period: float = Field(0.02, gt=0, description="period of the joint states (s): a plan starts from the "
                                "arm's angles of the last joint state before the latest /clock")
    pose_timeout: float = Field(10.0, gt=0, description="max wait for that odometry or those joint states (s)")
