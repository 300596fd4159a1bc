"""What `iqa nodes` and `iqa topics hz|info` compute from the graph tokens and the samples (no bus here)."""

from __future__ import annotations

import statistics
from dataclasses import dataclass, field

from schemas.graph import ParsedToken, ros_type_name

ROLE_OF_KIND = {"MP": "publishes", "MS": "subscribes", "SS": "serves", "SC": "calls"}


@dataclass
class NodeEntry:
    """One node of the graph and its entities, by kind."""

    name: str
    entities: dict[str, list[str]] = field(default_factory=lambda: {k: [] for k in ROLE_OF_KIND.values()})

    def as_dict(self) -> dict[str, object]:
        """JSON-able form."""
        return {"name": self.name, **{k: sorted(v) for k, v in self.entities.items()}}


def full_node_name(token: ParsedToken) -> str:
    """`/namespace/node` as `ros2 node list` prints it."""
    return f"{token.namespace.rstrip('/')}/{token.node}"


def nodes_of(tokens: list[ParsedToken], hide: set[str] = frozenset()) -> list[NodeEntry]:
    """Every node the tokens declare (their own NN token or any entity), with what each publishes, subscribes,
    serves and calls; the full names in `hide` left out."""
    nodes: dict[str, NodeEntry] = {}
    for t in tokens:
        name = full_node_name(t)
        if name in hide:
            continue
        entry = nodes.setdefault(name, NodeEntry(name))
        if t.kind in ROLE_OF_KIND:
            entry.entities[ROLE_OF_KIND[t.kind]].append(t.name)
    return sorted(nodes.values(), key=lambda n: n.name)


def topic_endpoints(tokens: list[ParsedToken], name: str) -> dict[str, object]:
    """Who publishes and who subscribes to the fully qualified topic `name`, and the types they announce."""
    pubs = sorted({full_node_name(t) for t in tokens if t.kind == "MP" and t.name == name})
    subs = sorted({full_node_name(t) for t in tokens if t.kind == "MS" and t.name == name})
    types = sorted({ros_type_name(t.dds_type) for t in tokens if t.kind in ("MP", "MS") and t.name == name})
    return {"publishers": pubs, "subscribers": subs, "announced_types": types}


@dataclass(frozen=True)
class Rate:
    """A topic's rate over a window: by the samples' own stamps and by their arrival here."""

    samples: int
    stamp_hz: float | None  # from the median step between stamps (None: no stamps, or all the same one)
    missed: int  # samples the stamps' gaps say never arrived here
    wall_hz: float | None
    wall_min_gap: float | None
    wall_max_gap: float | None
    wall_gap_std: float | None

    def as_dict(self) -> dict[str, object]:
        """JSON-able form, rounded."""
        return {k: (round(v, 6) if isinstance(v, float) else v) for k, v in self.__dict__.items()}


def rate_of(arrivals: list[float], stamps: list[float | None]) -> Rate:
    """The rate of samples that arrived at `arrivals` (monotonic s) with header stamps `stamps` (sim s or None): by
    stamp, the rate they are published at (the median forward step: a reset's step back and a lost sample's double
    step do not bend it) and how many the gaps say were lost on the way."""
    n = len(arrivals)
    gaps = [b - a for a, b in zip(arrivals, arrivals[1:], strict=False)]
    wall = (n - 1) / (arrivals[-1] - arrivals[0]) if n > 1 and arrivals[-1] > arrivals[0] else None
    known = [s for s in stamps if s is not None]
    steps = [b - a for a, b in zip(known, known[1:], strict=False) if b > a]  # a reset's step back is no interval
    period = statistics.median(steps) if steps else None
    missed = sum(max(round(d / period) - 1, 0) for d in steps) if period else 0
    return Rate(n, 1.0 / period if period else None, missed, wall, min(gaps) if gaps else None,
                max(gaps) if gaps else None, statistics.pstdev(gaps) if len(gaps) > 1 else None)
