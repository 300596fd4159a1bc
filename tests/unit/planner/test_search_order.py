"""The planner's choice of the next receptacle: expected steps until the search ends."""

from __future__ import annotations

import math

import pytest

from services.planner.search_order import (
    Place,
    Search,
    expected_steps,
    greedy_order,
    next_place,
    optimal_next_place,
    visit_steps,
)


def row(*xs: float, mass: float = 0.0) -> list[Place]:
    """Places along the x axis, named a, b, c, ..."""
    return [Place(chr(ord("a") + i), x, 0.0, False, mass) for i, x in enumerate(xs)]


def test_visit_steps_count_travel_turns_looking_and_opening() -> None:
    shut = Place("p", 3.0, 4.0, False, 0.0)
    door = Place("q", 3.0, 4.0, True, 0.0)
    assert visit_steps(0.0, 0.0, shut) == pytest.approx(5 * 4 + 2 + 2)
    assert visit_steps(0.0, 0.0, door) > visit_steps(0.0, 0.0, shut)


def test_expected_steps_weigh_each_visit_by_the_chance_the_search_goes_on() -> None:
    a, b = Place("a", 1.0, 0.0, False, 0.25), Place("b", 2.0, 0.0, False, 0.25)
    search = Search(absent=0.5)
    # the search goes on after a with probability (0.5 + 0.25) / 1.0
    want = visit_steps(0, 0, a) + 0.75 * visit_steps(1, 0, b)
    assert expected_steps(0.0, 0.0, [a, b], search) == pytest.approx(want)


def test_a_search_that_must_see_everything_does_not_start_near_and_come_back_far() -> None:
    # counting: nothing ends the search early; nearest first (b at 1 m) would leave 4.1 m back to a
    places = row(-1.1, 1.0, 2.0, 3.0)
    assert greedy_order(0.0, 0.0, places)[0].name == "b"
    assert next_place(0.0, 0.0, places).name == "a"


def test_a_likely_place_goes_first_only_if_the_target_is_likely_there_at_all() -> None:
    near = row(1.0, 2.0, 3.0)
    far = Place("z", -5.0, 0.0, False, 0.0)
    likely = [*(Place(p.name, p.x, p.y, p.openable, 0.01) for p in near), Place("z", far.x, far.y, False, 0.9)]
    assert next_place(0.0, 0.0, likely, Search(absent=0.07)).name == "z"
    faint = [*(Place(p.name, p.x, p.y, p.openable, 0.01) for p in near), Place("z", far.x, far.y, False, 0.05)]
    assert next_place(0.0, 0.0, faint, Search(absent=0.92)).name == "a"


def test_early_stop_pulls_the_search_to_the_last_place_of_the_critical_region() -> None:
    places = row(1.0, 2.0, 3.0, -4.0)
    assert next_place(0.0, 0.0, places).name == "a"
    assert next_place(0.0, 0.0, places, Search(ends_after=frozenset({"d"}))).name == "d"
    # a region place already seen no longer counts: the region left is what must be seen
    assert next_place(0.0, 0.0, places, Search(ends_after=frozenset({"d", "seen"}))).name == "d"


def test_the_choice_is_deterministic_and_empty_without_places() -> None:
    twins = [Place("y", 1.0, 0.0, False, 0.0), Place("x", -1.0, 0.0, False, 0.0)]
    assert next_place(0.0, 0.0, twins).name == "x"
    assert next_place(0.0, 0.0, list(reversed(twins))).name == "x"
    assert next_place(0.0, 0.0, []) is None


def test_a_count_that_ends_with_the_region_heads_through_the_region_the_shortest_way() -> None:
    # only seeing all of a, e and f ends the search: a (a door) first and then down to f and e is
    # 34 steps; e first, as the nearest-place completions rated it, is 41
    xy = {"a": (-0.3, 0.9), "b": (1.4, 1.6), "c": (0.0, -0.3), "d": (0.8, 0.3), "e": (0.8, -1.6),
          "f": (0.3, -1.4), "g": (-1.7, 1.0)}
    places = [Place(n, x, y, n == "a", 0.0) for n, (x, y) in xy.items()]
    ends, x, y, tour = {"a", "e", "f"}, 0.0, 0.0, []
    while ends:
        place = next_place(x, y, places, Search(1.0, frozenset(ends)))
        tour.append(place.name)
        places.remove(place)
        ends.discard(place.name)
        x, y = place.x, place.y
    assert tour == ["a", "f", "e"]
    assert greedy_order(0.0, 0.0, places, rule="region") == greedy_order(0.0, 0.0, places, rule="nearest")
    with pytest.raises(ValueError, match="unknown greedy rule"):
        greedy_order(0.0, 0.0, places, rule="random")


def test_the_exact_order_starts_the_best_of_all_orders() -> None:
    import itertools
    import random

    from services.planner.search_order import optimal_next_place

    rng = random.Random(7)
    for trial in range(40):
        n = rng.randint(1, 6)
        places = [Place(f"p{i}", rng.uniform(0, 5), rng.uniform(0, 4), rng.random() < 0.4, rng.random() * 0.3)
                  for i in range(n)]
        ends = frozenset(p.name for p in places if rng.random() < 0.3) if trial % 2 else frozenset()
        search = Search(absent=rng.choice([0.0, 0.5, 1.0]), ends_after=ends)
        best = min(expected_steps(1.0, 1.0, list(order), search) for order in itertools.permutations(places))
        first = optimal_next_place(1.0, 1.0, places, search)
        rest = [p for p in places if p is not first]
        # the best order that starts at the chosen place costs the optimum, and no greedy order does better
        assert min(expected_steps(1.0, 1.0, [first, *order], search)
                   for order in itertools.permutations(rest)) == pytest.approx(best)
        chosen = next_place(1.0, 1.0, places, search)
        assert best <= min(expected_steps(1.0, 1.0, [chosen, *greedy_order(chosen.x, chosen.y,
                                                                           [p for p in places if p is not chosen],
                                                                           search, rule)], search)
                           for rule in ("chance", "nearest", "region")) + 1e-9
    assert optimal_next_place(0.0, 0.0, []) is None


def test_a_place_behind_a_wall_is_as_far_as_the_way_round_it() -> None:
    near, far = Place("near", 1.0, 0.0, False, 0.5), Place("far", 0.0, 2.0, False, 0.5)
    assert next_place(0.0, 0.0, [near, far], Search(absent=0.0)).name == "near"

    def round_a_wall(x: float, y: float, place: Place) -> float:  # a wall between the start and "near"
        return 6.0 if place.name == "near" and x < 0.5 else math.hypot(place.x - x, place.y - y)

    assert visit_steps(0.0, 0.0, near, round_a_wall) == pytest.approx(6 * 4 + 2 + 2)
    assert next_place(0.0, 0.0, [near, far], Search(absent=0.0), round_a_wall).name == "far"
    assert optimal_next_place(0.0, 0.0, [near, far], Search(absent=0.0), round_a_wall).name == "far"
