"""The receptacles that hold a critical region steer the search; cells spilled past a receptacle's edge count."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from services.planner.episode import EpisodeRunner
from services.planner.layout import HomeLayout
from services.planner.settings import PlannerCoreSettings
from world.grid import GridSpec
from world.scene import DEFAULT_SCENE, load_scene

SPEC = GridSpec(-0.5, -0.5, 0.25, 26, 24)


@pytest.fixture(scope="module")
def layout() -> HomeLayout:
    """The default home's layout."""
    return HomeLayout(load_scene(DEFAULT_SCENE))


def cell_at(x: float, y: float) -> tuple[int, int]:
    r, c, inside = SPEC.cells_of(np.array([[x, y]]))
    assert inside[0]
    return int(r[0]), int(c[0])


def table_region(layout: HomeLayout) -> tuple[np.ndarray, tuple[int, int], tuple[int, int]]:
    """The table top's cells plus one cell just past its +x edge and one in the middle of the floor."""
    under = layout.receptacle_cells("table_top", SPEC)
    rows, cols = np.nonzero(under)
    spill = (int(rows.min()), int(cols.max()) + 1)  # the next column: its center is under a cell past the edge
    far = cell_at(3.9, 2.9)
    region = under.copy()
    region[spill] = region[far] = True
    return region, spill, far


def test_receptacle_distance_is_zero_under_it_and_grows_away(layout: HomeLayout) -> None:
    dist = layout.receptacle_distance("sink", SPEC)
    assert (dist[layout.receptacle_cells("sink", SPEC)] == 0.0).all()
    _, y = SPEC.center_of(*cell_at(4.04, 3.2))  # straight in front of the sink (its region ends at y 3.86)
    assert dist[cell_at(4.04, 3.2)] == pytest.approx(3.86 - y, abs=0.01)
    assert dist[cell_at(1.0, 1.0)] > 2.0


def test_a_cell_past_the_edge_is_held_by_the_nearest_receptacle_within_the_margin(layout: HomeLayout) -> None:
    region, spill, far = table_region(layout)
    names = [r.name for r in layout.scene.receptacles]
    holders = layout.region_holders(region, names, SPEC, margin=0.25)
    assert set(holders) == {"table_top"}
    assert holders["table_top"][spill] and not holders["table_top"][far]
    assert holders["table_top"].sum() == region.sum() - 1
    assert not layout.region_holders(region, names, SPEC, margin=0.0)["table_top"][spill]
    assert layout.region_holders(np.zeros_like(region), names, SPEC, margin=0.25) == {}


def test_a_spilled_cell_goes_to_the_nearest_of_two_neighbours(layout: HomeLayout) -> None:
    names = [r.name for r in layout.scene.receptacles]
    fridge, cabinet = layout.receptacle_distance("fridge", SPEC), layout.receptacle_distance("cabinet_0", SPEC)
    between = (fridge > 0) & (cabinet > 0) & (np.minimum(fridge, cabinet) <= 0.25)
    for name in names:
        between &= layout.receptacle_distance(name, SPEC) >= np.minimum(fridge, cabinet)
    rows, cols = np.nonzero(between & (np.abs(fridge - cabinet) > 0.02))
    assert len(rows) >= 2, "the default home has cells by both the fridge and cabinet_0"
    for r, c in zip(rows, cols, strict=True):
        region = np.zeros(SPEC.shape, dtype=bool)
        region[r, c] = True
        holders = layout.region_holders(region, names, SPEC, margin=0.25)
        assert list(holders) == ["fridge" if fridge[r, c] < cabinet[r, c] else "cabinet_0"]


def test_spilled_cells_let_the_search_head_for_the_region(layout: HomeLayout) -> None:
    region, _, far = table_region(layout)
    region[far] = False  # the table's cells and one spilled: held below θ without the margin
    targets = [SimpleNamespace(receptacle=r.name) for r in layout.scene.receptacles]

    def steered(margin: float) -> set[str]:
        runner = EpisodeRunner(layout, None, PlannerCoreSettings(region_margin=margin))  # type: ignore[arg-type]
        return runner._region_receptacles(runner._region_holders(targets, region, SPEC), region)  # type: ignore[arg-type]

    assert region.sum() * 0.95 > region.sum() - 1
    assert steered(0.25) == {"table_top"}
    assert steered(0.0) == set()


def test_no_early_stop_on_a_region_spread_over_most_receptacles(layout: HomeLayout) -> None:
    from services.planner.question import parse_question

    targets = [SimpleNamespace(receptacle=r.name) for r in layout.scene.receptacles]
    runner = EpisodeRunner(layout, None, PlannerCoreSettings())  # type: ignore[arg-type]
    count, exists = parse_question("How many apples are there?"), parse_question("Is there an apple in the room?")
    table = layout.receptacle_cells("table_top", SPEC)
    spread = table.copy()
    for name in ("sink", "stove_burner", "fridge", "microwave"):
        spread |= layout.receptacle_cells(name, SPEC)

    def habitless(q: object, region: np.ndarray) -> bool:
        holders = runner._region_holders(targets, region, SPEC)  # type: ignore[arg-type]
        return runner._habitless(q, targets, holders)  # type: ignore[arg-type]

    four = table | layout.receptacle_cells("sink", SPEC) | layout.receptacle_cells("fridge", SPEC) \
        | layout.receptacle_cells("microwave", SPEC)
    assert (runner.settings.count_region_share, runner.settings.existence_region_share) == (0.5, 0.6)
    assert habitless(count, spread)  # 5 of 7 receptacles
    assert habitless(count, four)  # 4 of 7
    assert not habitless(count, table)
    assert habitless(exists, spread)
    assert not habitless(exists, four)
    assert not habitless(exists, table)
