"""Doors left open and the ways they block: routes round a leaf, re-grasps on the robot's side, closing first.

home_025 of the default dataset has a table 1.1 m in front of its counter; a cabinet door open there closes
the gap, and the way from one side of it to the other runs round the table.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

from bus.motion import Motion
from iqa.evaluation.dataset import generate_dataset, home_scene
from services.planner.episode import BLOCKING_DETOUR, EpisodeRunner
from services.planner.layout import NEAR_SUFFIX, REGRASP_DETOUR, WIDEN_SUFFIX, HomeLayout
from services.planner.navigator import route_lengths
from services.planner.search_order import Place
from services.planner.settings import PlannerCoreSettings
from world.grid import GridSpec
from world.scene import Scene

CABINET_0_APPROACH = (2.36, 1.25, -2.36)  # opens cabinet_0 to 0.75 rad (its door search's result)
CABINET_1_APPROACH = (3.46, 1.65, -1.05)  # opens cabinet_1 to 1.05 rad
CABINET_1_VIEW = (3.76, 1.525, -1.92)
FAR_SIDE = (3.36, 1.65, -1.57)  # a re-grasp of cabinet_0 from beyond its leaf


@cache
def home_025() -> Scene:
    """home_025 of the default dataset (generating the dataset takes ~20 s)."""
    return home_scene(generate_dataset(0).home("home_025"))


def home_025_layout() -> HomeLayout:
    """home_025's layout with both cabinets' door searches given (the searches take minutes)."""
    layout = HomeLayout(home_025())
    layout._planned.update({"cabinet_0": (CABINET_0_APPROACH, 0.75), "cabinet_0" + WIDEN_SUFFIX: (None, None),
                            "cabinet_1": (CABINET_1_APPROACH, 1.05), "cabinet_1" + WIDEN_SUFFIX: (None, None)})
    return layout


@pytest.fixture(scope="module")
def layout() -> HomeLayout:
    return home_025_layout()


def test_routes_go_round_a_wall_through_its_gap() -> None:
    free = np.ones((10, 10), dtype=bool)
    free[5, :9] = False  # a wall with a gap at the last column
    free[8, 0] = False
    route = route_lengths(free, (0, 0))
    assert route[0, 3] == pytest.approx(3.0)
    assert route[9, 0] > 2 * 9.0  # to the gap and back
    assert math.isinf(route[8, 0]) and math.isinf(route[5, 0])
    walled = free.copy()
    walled[5, 9] = False
    assert math.isinf(route_lengths(walled, (0, 0))[9, 0])


@pytest.mark.slow
def test_an_open_leaf_across_the_gap_sends_the_way_round_the_table(layout: HomeLayout) -> None:
    across = layout.detour_by_leaf(CABINET_1_VIEW[:2], CABINET_0_APPROACH[:2], "cabinet_1")
    assert across > BLOCKING_DETOUR
    assert layout.detour_by_leaf(CABINET_1_VIEW[:2], (4.46, 1.35), "cabinet_1") < 0.25  # the garbage can: this side


@pytest.mark.slow
def test_the_way_to_the_table_goes_round_it(layout: HomeLayout) -> None:
    table = layout.viewpoints["table_top"]  # behind the table, seen from the counter's side
    place = Place("table_top", table.pose[0], table.pose[1], False, 0.0)
    straight = math.hypot(place.x - 2.26, place.y - 1.32)
    assert layout.way_to(2.26, 1.32, place) > straight + 0.5
    sink = layout.viewpoints["sink"]  # along the counter: no furniture between
    along = Place("sink", sink.pose[0], sink.pose[1], False, 0.0)
    assert layout.way_to(2.26, 1.32, along) == pytest.approx(math.hypot(along.x - 2.26, along.y - 1.32), rel=0.1)


@pytest.mark.slow
def test_a_re_grasp_stands_on_the_robots_side_of_the_leaf(layout: HomeLayout) -> None:
    near = layout.reachable_near(CABINET_0_APPROACH[:2], [("cabinet_0", 0.75)], REGRASP_DETOUR)
    assert layout._cell_of(near, CABINET_0_APPROACH[:2]) and layout._cell_of(near, (1.91, 1.49))  # the sink's viewpoint
    assert not layout._cell_of(near, FAR_SIDE[:2])


def test_the_re_grasp_search_prefers_a_pose_this_side_of_the_leaf(monkeypatch: pytest.MonkeyPatch) -> None:
    layout = home_025_layout()
    del layout._planned["cabinet_0" + WIDEN_SUFFIX]
    searched: list[str] = []
    key = "cabinet_0" + WIDEN_SUFFIX
    found = {key: (FAR_SIDE, 1.5), key + NEAR_SUFFIX: (CABINET_0_APPROACH, 1.2)}

    def search(key_name, container, angles, start, avoid=(), within=None):
        searched.append(key_name)
        if key_name.endswith(NEAR_SUFFIX):
            assert within is not None and not layout._cell_of(within, FAR_SIDE[:2])
        return found.get(key_name, (None, None))

    monkeypatch.setattr(layout, "_search", search)
    assert layout.widen_pose("cabinet_0") == CABINET_0_APPROACH and layout.opening("cabinet_0") == 1.2
    # a re-grasp found on this side already is kept without a second search
    found[key] = ((2.3, 1.3, -2.0), 1.5)
    del layout._planned[key]
    searched.clear()
    assert layout.widen_pose("cabinet_0") == (2.3, 1.3, -2.0)
    assert not [k for k in searched if k.endswith(NEAR_SUFFIX)]


class _Robot:
    """An executor whose motions always succeed: the base goes where it is sent."""

    def __init__(self, pose: tuple[float, float, float]) -> None:
        self.pose = pose
        self.spec = GridSpec(0.0, 0.0, 0.05, 100, 100)

    def base_pose(self) -> tuple[float, float, float]:
        return self.pose

    def occupancy(self) -> tuple[GridSpec, np.ndarray]:
        return self.spec, np.zeros(self.spec.shape, dtype=bool)

    def navigate(self, waypoints: list[tuple[float, float, float]]) -> Motion:
        start, self.pose = self.pose, waypoints[-1]
        return Motion(True, "", 0.0, distance=math.dist(start[:2], self.pose[:2]))

    def arm(self, primitive: str, container: str = "", max_angle: float = 0.0) -> Motion:
        return Motion(True, "", 0.0)


@pytest.mark.parametrize(("goal", "closes"), [(CABINET_0_APPROACH, True), ((4.46, 1.35, -1.44), False)])
def test_the_door_just_looked_behind_is_closed_only_if_it_is_in_the_way(
        layout: HomeLayout, goal: tuple[float, float, float], closes: bool) -> None:
    for setting in (True, False):
        runner = EpisodeRunner(layout, _Robot(CABINET_1_VIEW), PlannerCoreSettings(close_blocking_doors=setting))
        runner.steps, runner.path, runner.t_end, runner.primitives = 0, 0.0, 0.0, []
        runner._close_if_in_the_way(goal)  # no door open yet: nothing to close
        assert runner.primitives == []
        runner.left_open = ("cabinet_1", CABINET_1_APPROACH)
        runner._close_if_in_the_way(goal)
        assert ("close(cabinet_1)" in runner.primitives) == (closes and setting)
        assert runner.left_open is None or not setting
