"""Settings of the mapping service."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field
from pydantic_settings import SettingsConfigDict

from bus.settings import ServiceSettings
from services.mapping.localise import LocalisationSettings
from services.mapping.occupancy import OccupancySettings
from services.mapping.odometry import OdometrySettings
from services.mapping.relocalise import RelocalisationSettings
from services.mapping.semantic import SemanticMapSettings
from world.scene import DEFAULT_SCENE

MemoryMode = Literal["thesis", "prior", "none"]
DecayMode = Literal["uniform", "observed"]


class GridSettings(BaseModel):
    """Cell sizes of the maps and the margin around the home's walls."""

    model_config = ConfigDict(extra="forbid")
    semantic_resolution: float = Field(0.25, gt=0, description="semantic map cell (IQA used 0.25 m)")
    occupancy_resolution: float = Field(0.05, gt=0)
    margin: float = Field(0.5, ge=0, description="grid margin beyond the room's walls (m)")


class SemanticSettings(BaseModel):
    """Parameters of the live semantic map (see services/mapping/semantic.py)."""

    model_config = ConfigDict(extra="forbid")
    alpha: float = Field(0.5, gt=0, le=1, description="moving-average weight of the newest frame")
    min_points_seen: int = 3
    min_score: float = Field(0.3, ge=0, le=1, description="detections scored below this open or update no track "
                             "(binds only if perception's own score threshold is lower)")
    object_merge_radius: float = 0.15
    exclusive_radius: float = Field(0.035, ge=0, description="object tracks of two classes closer than this (xy) "
                                    "are one misread object")
    min_observations: int = 2
    min_detection_rate: float = Field(0.5, ge=0, le=1, description="share of the frames that had an object track "
                                      "in view that must have detected it for it to count")
    min_track_score: float = Field(0.0, ge=0, le=1, description="mean detection score a track needs to count "
                                   "(0: any)")

    def core(self) -> SemanticMapSettings:
        """The core's settings."""
        return SemanticMapSettings(**self.model_dump())  # same names: every setting reaches the core


class MemorySettings(BaseModel):
    """The home's memory: where it is kept, its decay, and how the live map uses it."""

    model_config = ConfigDict(extra="forbid")
    store: Path = Field(Path("var/memory.sqlite"), description="SQLite file of the memorial store")
    decay_lambda: float = Field(0.5, gt=0, le=1, description="eq. 3.2's λ: share forgotten per task (1 = none kept)")
    decay_mode: DecayMode = "uniform"
    mode: MemoryMode = Field("thesis", description="thesis: live map starts as the memorial map; prior: kept "
                             "apart for the planner; none: no memory")
    tracked_lambdas: tuple[float, ...] = (1.0, 0.75, 0.5, 0.25)


class MappingCoreSettings(BaseModel):
    """What the mapping core reads (MappingCore, home_grids): grids, odometry, localisation, occupancy,
    the semantic map, the sensor periods of the barrier and the coverage range.

    A plain model: building it reads no environment. MappingSettings inherits these fields, so each keeps
    its env name there (IQA_MAPPING_GRID__MARGIN) and its YAML key.
    """

    model_config = ConfigDict(extra="forbid")
    grid: GridSettings = Field(default_factory=GridSettings)
    odometry: OdometrySettings = Field(default_factory=OdometrySettings)
    localisation: LocalisationSettings = Field(default_factory=LocalisationSettings)
    relocalisation: RelocalisationSettings = Field(default_factory=RelocalisationSettings)
    occupancy: OccupancySettings = Field(default_factory=OccupancySettings)
    semantic: SemanticSettings = Field(default_factory=SemanticSettings)
    laser_period: float = Field(0.1, gt=0, description="scan period of the lasers (s), for the sim-time barrier")
    camera_period: float = Field(0.2, gt=0, description="frame period of the camera (s), for the barrier")
    coverage_range: float = Field(2.0, gt=0, description="a cell counts as seen only from this close (m): "
                                  "small objects are not detected from farther away")

    def core(self) -> MappingCoreSettings:
        """A plain MappingCoreSettings copy of the core's fields, without the node's.

        The node passes this, not its service settings, so the core gets the same plain model in the running
        stack as in the in-process path (bench, replay, tests), which builds MappingCoreSettings directly: a
        core reaching for a node field fails alike in both, and a core never holds a BaseSettings. The copy is
        made once.
        """
        return MappingCoreSettings.model_validate(self.model_dump(include=set(MappingCoreSettings.model_fields)))


class MappingSettings(ServiceSettings, MappingCoreSettings):
    """Typed settings of the mapping service (env prefix IQA_MAPPING_): the core's, the memory and the node's."""

    model_config = SettingsConfigDict(env_prefix="IQA_MAPPING_", env_nested_delimiter="__", extra="forbid")
    home: str = Field("default", description="name of the home in the memorial store")
    home_file: Path = Field(DEFAULT_SCENE, description="the home's static layout (walls, dock, containers)")
    memory: MemorySettings = Field(default_factory=MemorySettings)
    map_rate_hz: float = Field(10.0, gt=0, description="max rate of map publications (wall clock)")
