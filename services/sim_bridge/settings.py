"""Settings of the sim_bridge service."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field
from pydantic_settings import SettingsConfigDict

from bus.settings import ServiceSettings
from world.scene import DEFAULT_SCENE
from world.sensors import CameraSpec, LaserSpec


class LaserSettings(BaseModel):
    """One 2D laser scanner's resolution, field of view, range and noise."""

    model_config = ConfigDict(extra="forbid")
    num_rays: int = Field(1440, ge=16)
    fov_deg: float = Field(270.0, gt=0, le=360)
    range_min: float = Field(0.05, gt=0)
    range_max: float = Field(10.0, gt=0)
    noise_std: float = Field(0.005, ge=0)
    rate_hz: float = Field(10.0, gt=0, description="at 5 Hz the map smears in the planner's fast turns")

    def spec(self) -> LaserSpec:
        """The sensor model's spec."""
        half = math.radians(self.fov_deg) / 2
        return LaserSpec(self.num_rays, -half, half, self.range_min, self.range_max, self.noise_std, self.rate_hz)


class CameraSettings(BaseModel):
    """The wrist RGB-D camera's resolution, field of view, depth range and rate."""

    model_config = ConfigDict(extra="forbid")
    width: int = Field(320, ge=8)
    height: int = Field(240, ge=8)
    hfov_deg: float = Field(70.0, gt=1, lt=179)
    near: float = Field(0.05, gt=0)
    far: float = Field(8.0, gt=0)
    rate_hz: float = Field(5.0, gt=0)

    def spec(self) -> CameraSpec:
        """The sensor model's spec."""
        return CameraSpec(self.width, self.height, self.hfov_deg, self.near, self.far, self.rate_hz)


class SimCoreSettings(BaseModel):
    """What the simulation core reads (SimCore): physics rate, sensors, sensor rates, noise seed, grasp reach.

    A plain model: building it reads no environment. SimBridgeSettings inherits these fields, so each keeps
    its env name there (IQA_SIM_BRIDGE_CAMERA__RATE_HZ) and its YAML key.
    """

    model_config = ConfigDict(extra="forbid")
    physics_hz: float = Field(100.0, ge=100, le=5000, description="physics and controller rate; every sensor "
                              "rate divides it")
    noise_seed: int = 0
    laser: LaserSettings = Field(default_factory=LaserSettings)
    camera: CameraSettings = Field(default_factory=CameraSettings)
    joint_state_hz: float = Field(50.0, gt=0)
    clock_hz: float = Field(100.0, gt=0)
    truth_hz: float = Field(10.0, gt=0)
    grasp_radius: float = Field(0.07, gt=0, description="max tool-to-handle distance for a door grasp (m)")

    def core(self) -> SimCoreSettings:
        """A plain SimCoreSettings copy of the core's fields, without the node's.

        The node passes this, not its service settings, so the core gets the same plain model in the running
        stack as in the in-process path (bench, replay, tests), which builds SimCoreSettings directly: a core
        reaching for a node field fails alike in both, and a core never holds a BaseSettings. The copy is made
        once.
        """
        return SimCoreSettings.model_validate(self.model_dump(include=set(SimCoreSettings.model_fields)))


class SimBridgeSettings(ServiceSettings, SimCoreSettings):
    """Typed settings of the sim_bridge service (env prefix IQA_SIM_BRIDGE_): the core's and the node's."""

    model_config = SettingsConfigDict(env_prefix="IQA_SIM_BRIDGE_", env_nested_delimiter="__", extra="forbid")
    max_step_s: float = Field(60.0, gt=0, le=3600, description="longest sim/step (one call holds the service "
                              "for everyone until it ends)")
    mode: Literal["realtime", "lockstep"] = Field(
        "realtime", description="realtime: sim time follows the wall clock; lockstep: as fast as possible, "
        "and only while a command runs")
    scene_file: Path = DEFAULT_SCENE
    arrangement_seed: int | None = Field(0, description="arrangement sampled at start (None: no objects)")
    world_file: Path | None = Field(None, description="where the last scene and arrangement loaded are kept: a "
                                    "restarted simulator comes back to that home, not to scene_file and "
                                    "arrangement_seed (`iqa up` keeps it in the stack's folder)")
