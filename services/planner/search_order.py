"""Which receptacle to look at next: the one that makes the expected steps until the search ends least.

Each place still to be seen holds the target with some probability (its `mass`); with probability
`absent` the target is at none of them, and the search ends only when every place is seen, or when
early stop fires (once the places holding the critical region are all seen). Going to place c first
and then on by a greedy rule (highest chance of ending per step, nearest, or the region's places first;
the best of the three) costs, in expectation, the sum of each visit's steps times the probability that
the search is still going when it starts; the next place is the c with the least such sum. With equal
masses this is a one-step look-ahead on the nearest-neighbour tour (it does not start at a near place
that leaves a long way back); a place the memory marks as likely goes first only when the detour pays for itself,
given the chance that the target is not there at all. `optimal_next_place` finds the first place of the
best of all orders instead (exact for up to EXACT_MAX_PLACES places; `policy.search_order` "exact").
Distances are straight lines, or given a `way`, e.g. routes round the furniture (`HomeLayout.way_to`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

STEPS_PER_METRE = 4.0  # navigation counts a step per 0.25 m moved
TURN_STEPS = 2.0  # turning toward a place and to its viewpoint's heading
LOOK_STEPS = 2.0  # the scan and the tuck
OPEN_STEPS = 4.0  # drive to the approach pose, open, back off or on to the viewpoint
OPEN_TRAVEL_SHARE = 0.5  # the approach pose lies off the way: its share of the travel again
REGRASP_STEPS = 4.0  # back off the opened door, drive to the second approach pose, open it wider


@dataclass(frozen=True)
class Place:
    """A receptacle still to be seen: where its viewpoint is, whether a door must be opened first, and the
    probability that the target is found there."""

    name: str
    x: float
    y: float
    openable: bool
    mass: float
    regrasp: bool = False  # its door is opened a second time, from another base pose


@dataclass(frozen=True)
class Search:
    """What ends the search besides finding the target: the probability it is at none of the places,
    and the places whose sight fires early stop once all are seen (empty: early stop cannot fire)."""

    absent: float = 1.0
    ends_after: frozenset[str] = frozenset()


Way = Callable[[float, float, "Place"], float]  # metres the base drives from (x, y) to a place's viewpoint


def straight(x: float, y: float, place: Place) -> float:
    """The straight-line distance to a place's viewpoint."""
    return math.hypot(place.x - x, place.y - y)


def visit_steps(x: float, y: float, place: Place, way: Way = straight) -> float:
    """Estimated primitive steps to go from (x, y) to a place (`way` metres away) and look at it."""
    travel = way(x, y, place) * STEPS_PER_METRE + TURN_STEPS
    opening = OPEN_STEPS + OPEN_TRAVEL_SHARE * travel if place.openable else 0.0
    opening += REGRASP_STEPS if place.openable and place.regrasp else 0.0
    return travel + LOOK_STEPS + opening


class _Progress:
    """How likely the search is still going as places are seen."""

    def __init__(self, places: Sequence[Place], search: Search) -> None:
        self.absent = max(search.absent, 0.0)
        self.left = sum(max(p.mass, 0.0) for p in places)
        self.ends = set(search.ends_after) & {p.name for p in places}

    def hazard(self, place: Place) -> float:
        """Probability the search ends at this place, given it is still going."""
        if self.ends == {place.name}:
            return 1.0
        now = self.absent + self.left
        return max(place.mass, 0.0) / now if now > 0 else 1.0

    def see(self, place: Place) -> None:
        """The place was seen and the target not found there."""
        self.left -= max(place.mass, 0.0)
        self.ends.discard(place.name)


def expected_steps(x: float, y: float, order: Sequence[Place], search: Search = Search(),
                   way: Way = straight) -> float:
    """Expected steps until the search ends when the places are seen in this order from (x, y)."""
    total, going = 0.0, 1.0
    progress = _Progress(order, search)
    for place in order:
        total += going * visit_steps(x, y, place, way)
        going *= 1.0 - progress.hazard(place)
        progress.see(place)
        x, y = place.x, place.y
    return total


GREEDY_RULES = ("chance", "nearest", "region")


def greedy_order(x: float, y: float, places: Sequence[Place], search: Search = Search(),
                 rule: str = "chance", way: Way = straight) -> list[Place]:
    """The places by a greedy rule: highest chance of ending per step next ("chance"), nearest next
    ("nearest"), or the nearest place of the early-stop region next while any is left ("region": a count
    ends only once the whole region is seen, which no single place's chance shows); nearest and then name
    on ties."""
    if rule not in GREEDY_RULES:
        raise ValueError(f"unknown greedy rule {rule!r}; known: {', '.join(GREEDY_RULES)}")
    rest = sorted(places, key=lambda p: p.name)
    progress = _Progress(rest, search)
    out: list[Place] = []
    while rest:
        costs = [visit_steps(x, y, p, way) for p in rest]
        chance = [progress.hazard(p) if rule == "chance" else float(rule == "nearest" or p.name in progress.ends)
                  for p in rest]
        best = max(range(len(rest)), key=lambda i: (round(chance[i] / costs[i], 12), -costs[i]))
        place = rest.pop(best)
        progress.see(place)
        out.append(place)
        x, y = place.x, place.y
    return out


def next_place(x: float, y: float, places: Sequence[Place], search: Search = Search(),
               way: Way = straight) -> Place | None:
    """The place to see next from (x, y): least expected steps over it and the best of the greedy orders
    of the rest (ties: by name)."""
    best: tuple[float, Place] | None = None
    for place in sorted(places, key=lambda p: p.name):
        rest = [p for p in places if p.name != place.name]
        e = min(expected_steps(x, y, [place, *greedy_order(place.x, place.y, rest, search, rule, way)], search, way)
                for rule in GREEDY_RULES)
        if best is None or e < best[0] - 1e-9:
            best = (e, place)
    return None if best is None else best[1]


EXACT_MAX_PLACES = 12  # 2^12 sets of places seen × 12 × 12 moves: ~1.7 M visit estimates, still well under a second


def _going_after(places: Sequence[Place], search: Search) -> list[float]:
    """Per set of places seen (a bit mask over `places`), the probability that the search is still going."""
    absent = max(search.absent, 0.0)
    masses = [max(p.mass, 0.0) for p in places]
    total = absent + sum(masses)
    ends = [i for i, p in enumerate(places) if p.name in search.ends_after]
    ends_mask = sum(1 << i for i in ends)
    out = []
    for seen in range(1 << len(places)):
        if (ends and (seen & ends_mask) == ends_mask) or (total <= 0.0 and seen):
            out.append(0.0)
            continue
        found = sum(m for i, m in enumerate(masses) if seen >> i & 1)
        out.append((total - found) / total if total > 0.0 else 1.0)
    return out


def optimal_next_place(x: float, y: float, places: Sequence[Place], search: Search = Search(),
                       way: Way = straight) -> Place | None:
    """The first place of the order with the least expected steps of all orders (dynamic programming over
    the sets of places seen and the place last seen); `next_place` above it for more than EXACT_MAX_PLACES
    places. Ties: by name."""
    places = sorted(places, key=lambda p: p.name)
    n = len(places)
    if n == 0:
        return None
    if n > EXACT_MAX_PLACES:
        return next_place(x, y, places, search, way)
    going = _going_after(places, search)
    full = (1 << n) - 1
    step = [[visit_steps(a.x, a.y, b, way) for b in places] for a in places]
    # rest[seen][last]: least expected steps still to come, having seen `seen` and standing at place `last`
    rest = [[0.0] * n for _ in range(1 << n)]
    for seen in range(full - 1, 0, -1):
        if going[seen] == 0.0:
            continue
        for last in range(n):
            if seen >> last & 1:
                rest[seen][last] = min(going[seen] * step[last][q] + rest[seen | 1 << q][q]
                                       for q in range(n) if not seen >> q & 1)
    first = min(range(n), key=lambda q: (round(visit_steps(x, y, places[q], way) + rest[1 << q][q], 9),
                                         places[q].name))
    return places[first]
