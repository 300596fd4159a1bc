"""Containment is judged against the layout's receptacle regions: an object in the sink is not in the cabinet."""

from __future__ import annotations

import numpy as np
import pytest

from iqa.evaluation.dataset import generate_dataset, home_scene
from services.mapping.semantic import ObjectTrack
from services.planner.evidence import Observation, stands_in
from world.grid import GridSpec
from world.scene import Receptacle
from world.vocabulary import class_id

SPEC = GridSpec(0.0, 0.0, 0.25, 8, 8)
C = 1 + max(class_id(n) for n in ("container", "apple", "fridge", "sink", "cabinet"))


def object_at(name: str, x: float, y: float, bottom: float, size: float = 0.08) -> ObjectTrack:
    """A confirmed track of an object whose bottom is at `bottom`."""
    return ObjectTrack(class_id(name), np.array([x, y, bottom + size / 2]), np.full(3, size), observations=8,
                       weight=80.0)


def observation(*tracks: ObjectTrack) -> Observation:
    return Observation(SPEC, np.zeros(SPEC.shape, bool), np.zeros((*SPEC.shape, C), np.float32), tracks)


@pytest.mark.slow
def test_an_object_in_the_sink_is_not_in_the_cabinet_below() -> None:
    scene = home_scene(generate_dataset(0).home("home_027"))
    cabinets = [r for r in scene.receptacles if r.kind == "cabinet"]
    sink = scene.receptacle("sink")
    in_sink = object_at("container", sink.center[0] - 0.04, sink.center[1] + 0.21, sink.bottom)
    obs = observation(in_sink)
    assert obs.contained_in(class_id("container"), [sink])
    assert not obs.contained_in(class_id("container"), cabinets)
    cabinet = cabinets[0]
    in_cabinet = object_at("container", cabinet.center[0], cabinet.center[1], cabinet.bottom + 0.01)
    assert observation(in_cabinet).contained_in(class_id("container"), cabinets)
    assert not observation(in_cabinet).contained_in(class_id("container"), [sink])


def test_region_bounds_follow_the_receptacle_yaw() -> None:
    shelf = Receptacle(name="shelf", center=(1.0, 1.0, 0.6), size=(0.6, 0.2, 0.3), yaw=np.pi / 2, kind="cabinet",
                       container="shelf")
    # turned by 90 degrees: 0.2 m along x, 0.6 m along y
    assert stands_in(object_at("apple", 1.0, 1.25, 0.45), shelf, 0.0)
    assert not stands_in(object_at("apple", 1.25, 1.0, 0.45), shelf, 0.0)
    assert not stands_in(object_at("apple", 1.0, 1.0, 0.30), shelf, 0.0)  # below the support surface
    assert not stands_in(object_at("apple", 1.0, 1.0, 0.80), shelf, 0.0)  # above the region


def test_the_planner_counts_the_tracks_the_map_counts_by_the_mappings_settings() -> None:
    """Over the bus the planner reads the live map's tracks that count by mapping's own settings: a glimpse
    counts when mapping lets one observation count, and never when it does not."""
    from services.mapping.messages import live_layers, semantic_layers, semantic_msg
    from services.mapping.semantic import SemanticMap, SemanticMapSettings
    from services.planner.bus_executor import observation_of
    from world.detection import Detection

    sink = Receptacle(name="sink", center=(1.0, 1.0, 0.97), size=(0.48, 0.68, 0.3), kind="sink")
    apple = Detection(class_id("apple"), 0.9, (0, 0, 1, 1), (1.0, 1.0, 0.86), (0.08, 0.08, 0.08), 100)
    for min_observations, counted in ((1, 1), (2, 0)):
        m = SemanticMap(SPEC, C, SemanticMapSettings(min_observations=min_observations, xy_margin=0.05))
        m.update([apple], np.zeros((0, 3)))
        obs = observation_of(semantic_layers(semantic_msg(live_layers(m, "home", 0, 1.0))))
        assert obs.count(class_id("apple")) == counted
        assert obs.contained_in(class_id("apple"), [sink]) == bool(counted)
        assert obs.containment_margin == pytest.approx(0.05)
