"""Settings of the planner service."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator
from pydantic_settings import SettingsConfigDict

from bus.settings import ServiceSettings
from services.mapping.places import PLACE_DECAY
from services.planner.place_prior import DEFAULT_PLACE_PRIOR
from services.planner.steps import MAX_STEPS
from world.scene import DEFAULT_SCENE
from world.vocabulary import OBJECT_CLASSES


class PlannerCoreSettings(BaseModel):
    """The episode policy: memory use, early stop (eq. 3.4) and limits."""

    model_config = ConfigDict(extra="forbid")
    use_memory: bool = Field(True, description="steer the search by the home's memorial map")
    decay_lambda: float = Field(0.5, gt=0, le=1, description="λ of the memorial map (1 = no memory)")
    early_stop: bool = True
    theta: float = Field(0.95, gt=0, le=1, description="share of the critical region that must be seen")
    count_theta: float = Field(1.0, gt=0, le=1, description="the same for a count (with early_stop_counting): "
                               "every instance counts, so the share of the region left unseen is where one may be")
    count_region_share: float = Field(0.5, gt=0, le=1, description="a count stops early only while the receptacles "
                                      "holding its critical region are at most this share of all: a class the "
                                      "memory finds almost anywhere follows no habit the unseen rest can be "
                                      "judged by")
    existence_region_share: float = Field(0.6, gt=0, le=1, description="the same for an existence question: "
                                          "a region over most receptacles says the class goes anywhere (as on "
                                          "the static split), and the few left unseen may hold it")
    k: float = Field(3.0, gt=0, description="duration constant: the region is M* > λ^k")
    region_margin: float = Field(0.25, ge=0, description="a critical-region cell under no receptacle but this "
                                 "close to one (m) counts as its for steering the search to the region "
                                 "(objects by a small receptacle's edge spill into the next cell)")
    exploration: float = Field(0.05, ge=0, description="uniform prior mixed into the memory prior")
    presence_prior: float = Field(0.5, ge=0, le=1, description="probability, before looking, that the target of "
                                  "an existence or containment question is there at all (IQUAD: balanced answers)")
    trust_share: float = Field(0.6, ge=0, le=1, description="early stop only while at least this share of the "
                               "objects seen this task lie in their class's critical region (0: the thesis's rule)")
    trust_beyond_chance: float = Field(0.25, ge=0, le=1, description="...and the agreement must beat chance by "
                                       "this share of the way to 1: (share - chance) / (1 - chance), chance being "
                                       "the share of receptacles that hold each judged object's class region (a "
                                       "class found almost anywhere agrees with any arrangement; 0: off)")
    trust_min_objects: int = Field(2, ge=1, description="objects of classes with a critical region that must be "
                                   "seen before early stop may fire (with trust_share > 0)")
    region_seen_from_afar: bool = Field(False, description="count the critical region's cells as observed once "
                                        "in the camera's view (the thesis's rule), even inside a receptacle not yet "
                                        "looked into; default: a receptacle's cells count once the robot looked "
                                        "into it")
    early_stop_min_tasks: int = Field(4, ge=0, description="finished tasks the memory must fold in before early "
                                      "stop may fire: fewer arrangements do not yet show every place a class goes "
                                      "to (benchmarks/early_stop_risk.py)")
    early_stop_counting: bool = Field(True, description="let early stop end counting searches too (the thesis's "
                                      "rule), within count_theta and count_region_share: a count needs every "
                                      "instance (docs/results.md, 2026-12-19)")
    search_order: Literal["greedy", "exact"] = Field("greedy", description="how the next receptacle is chosen: "
                                                     "one step ahead of greedy orders, or the first of the best "
                                                     "of all orders (search_order.py)")
    route_distances: bool = Field(False, description="weigh the search order by the routes round the furniture "
                                  "(HomeLayout.way_to) instead of straight lines")
    max_steps: int = Field(MAX_STEPS, ge=1, le=MAX_STEPS)
    max_count: int = Field(3, ge=1, description="largest count asked (IQUAD: 0..3)")
    close_doors: bool = Field(False, description="close a container after looking inside (see README)")
    close_blocking_doors: bool = Field(True, description="before driving on, close the door just looked behind "
                                       "if its open leaf lengthens the way to the next receptacle by more than "
                                       "episode.BLOCKING_DETOUR (a leaf across the gap between a counter and a "
                                       "table sends the robot round the table)")
    look_closer: bool = Field(False, description="after scanning a surface from its viewpoint, drive up to it and "
                              "bring the wrist camera close (`look`) when the question's object is of a class in "
                              "look_classes (its small instances show too few pixels from the viewpoint)")
    look_classes: tuple[str, ...] = Field(("spoon", "fork", "knife", "plate"), description="classes worth a "
                                          "closer look: those the detector finds worst at under 24 pixels")
    look_when: Literal["always", "unsure"] = Field("always", description="which scanned receptacles get a closer "
                                                   "look: every one, or only those where the map is unsure (the "
                                                   "class detected there, confirmed or not, or other objects that "
                                                   "may hide it)")
    look_min_prob: float = Field(0.2, gt=0, le=1, description="with look_when=unsure: the live map's probability "
                                 "of the class somewhere over a receptacle that counts as a sign of it")
    early_stop_rule: Literal["thesis", "evidence"] = Field("thesis", description="what ends a search early: "
                                                           "the thesis's critical region (eq. 3.4, with the guards "
                                                           "above), or place evidence (docs/maps.md): a count or an "
                                                           "existence \"no\" ends once the receptacles not yet seen "
                                                           "hold the class with a chance within stop_risk")
    stop_risk: float = Field(0.01, ge=0, lt=1, description="with early_stop_rule=evidence: the chance accepted that "
                             "an unseen receptacle holds the class when the search ends")
    place_decay: float = Field(PLACE_DECAY, gt=0, le=1, description="with early_stop_rule=evidence: the share of place "
                               "evidence forgotten per task (docs/maps.md), apart from the memorial map's λ: a "
                               "home's habits change more slowly than its arrangements")
    place_habits: bool = Field(True, description="with early_stop_rule=evidence: whether the prior holds what other "
                               "homes keep per receptacle kind (mixed with \"anywhere\" by how well each explains "
                               "the home's evidence); false: one rate per class in any receptacle, the home's own "
                               "evidence alone telling its places apart")
    place_prior: Path = Field(DEFAULT_PLACE_PRIOR, description="with early_stop_rule=evidence: what homes in general "
                              "hold where (`iqa train place-prior`, training homes only)")

    @field_validator("look_classes")
    @classmethod
    def _known_classes(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        unknown = sorted(set(v) - set(OBJECT_CLASSES))
        if unknown:
            raise ValueError(f"unknown object classes {unknown}; known: {', '.join(OBJECT_CLASSES)}")
        return v


class PlannerSettings(ServiceSettings):
    """Typed settings of the planner service (env prefix IQA_PLANNER_)."""

    model_config = SettingsConfigDict(env_prefix="IQA_PLANNER_", env_nested_delimiter="__", extra="forbid")
    home: str = "default"
    home_file: Path = DEFAULT_SCENE
    policy: PlannerCoreSettings = Field(default_factory=PlannerCoreSettings)
    barrier_timeout: float = Field(30.0, gt=0, description="max wait for mapping after a primitive (s)")
    watch_period: float = Field(1.0, gt=0, le=5, description="while waiting on mapping's barrier, how often the "
                                "planner looks whether a process of the stack went down (s): a question in flight "
                                "then fails at once, naming it, instead of at the barrier's timeout")
    laser_period: float = Field(0.1, gt=0, description="scan period of the lasers (s): the last scan of a primitive "
                                "ending at t is at most this old")
