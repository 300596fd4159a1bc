"""The planner's two search orders on random rooms: expected steps of the whole search, and time per choice.

Each room has `--places` receptacles at random spots in a 5 m × 4 m kitchen (half of them with doors),
each holding the target with a random share of the probability that it is there at all (absent 0.5, as
an existence question) or with none (absent 1.0: a count sees everything). Both orders are followed to
the end from the same start, choosing one place at a time as the planner does; reported: the mean
expected steps (`search_order.expected_steps`) of each and the median time of one choice.

    .venv/bin/python benchmarks/search_order.py --rooms 200 --places 8
"""

from __future__ import annotations

import argparse
import random
from collections.abc import Callable, Sequence

from common import command_line, machine, median_ms

from services.planner.search_order import Place, Search, expected_steps, next_place, optimal_next_place

Chooser = Callable[[float, float, Sequence[Place], Search], Place | None]


def room(rng: random.Random, n: int) -> list[Place]:
    """Random receptacles of one room."""
    return [Place(f"p{i}", rng.uniform(0.0, 5.0), rng.uniform(0.0, 4.0), rng.random() < 0.5, rng.random() * 0.2)
            for i in range(n)]


def follow(choose: Chooser, places: Sequence[Place], search: Search, x: float = 1.0, y: float = 1.0
           ) -> list[Place]:
    """The order a chooser gives when asked again after every place."""
    left, order = list(places), []
    while left:
        nxt = choose(x, y, left, search)
        if nxt is None:
            break
        order.append(nxt)
        left.remove(nxt)
        x, y = nxt.x, nxt.y
    return order


def main() -> None:
    """Print the comparison."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rooms", type=int, default=200)
    ap.add_argument("--places", type=int, default=8)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    rng = random.Random(args.seed)
    totals = {"greedy": 0.0, "exact": 0.0}
    better = 0
    for _ in range(args.rooms):
        places, search = room(rng, args.places), Search(absent=rng.choice([0.5, 1.0]))
        greedy = expected_steps(1.0, 1.0, follow(next_place, places, search), search)
        exact = expected_steps(1.0, 1.0, follow(optimal_next_place, places, search), search)
        totals["greedy"] += greedy
        totals["exact"] += exact
        better += exact < greedy - 1e-9
    places, search = room(rng, args.places), Search(absent=0.5)
    print(f"# {command_line()}\n# {machine()}")
    for name, choose in (("greedy", next_place), ("exact", optimal_next_place)):
        ms = median_ms(lambda choose=choose: choose(1.0, 1.0, places, search), runs=20)
        print(f"{name:6s}: mean expected steps {totals[name] / args.rooms:.2f}, one choice {ms:.2f} ms")
    print(f"exact shorter in {better} of {args.rooms} rooms "
          f"({1.0 - totals['exact'] / totals['greedy']:.1%} fewer expected steps)")


if __name__ == "__main__":
    main()
