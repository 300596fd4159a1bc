"""How sure the home's memory is of each place: per (receptacle, class) decayed evidence, a Beta posterior over
"this receptacle holds the class in a task", and the chance that the places a search has not seen hold it.

Conventions
-----------
For the receptacles r = 1..R of a home and the classes c, a finished task says for each r whether it looked at
r (``l_r`` in {0, 1}) and, if so, whether it found c there (``f_rc`` in {0, 1}, only where ``l_r = 1``). With the
share forgotten per task λ (as in the memorial map, eq. 3.2) and ``κ = 1 − λ``, the evidence after n tasks is::

    L_r  = Σ_i κ^(n−i) l_r,i          (how much looking at r, recent looks counting most)
    F_rc = Σ_i κ^(n−i) f_rc,i         (how much finding c there)

by the recursion ``L = κ L + l``, ``F = κ F + f``: O(R·C) per task whatever n is. With a prior presence
``π_rc`` (what homes in general hold in a receptacle of r's kind; `PRIOR_TASKS` pseudo-tasks of weight), the
posterior mean of "r holds c" is::

    p_rc = (F_rc + a π_rc) / (L_r + a)

A place the search has not looked at for many tasks keeps the prior's uncertainty (its evidence ages away)
instead of decaying towards "never", as the memorial map's cells do under tasks that did not see them. The
chance that some place not yet seen in this task holds an instance of c is::

    P_miss(c | seen) = 1 − Π_{r not seen} (1 − p_rc)

and a count, or an existence "no", may stop early once ``P_miss ≤ ε`` (the risk accepted).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from services.mapping.memory import check_lam

PRIOR_TASKS = 1.0  # weight of the prior, in tasks of evidence
PLACE_DECAY = 0.05  # share of the evidence forgotten per task by default: habits change slower than arrangements
CLIP = 0.01  # a prior rate is taken within [CLIP, 1 - CLIP] when judging how well it explains the evidence


@dataclass
class PlaceEvidence:
    """Decayed looking and finding per receptacle and class in one home, for one λ."""

    receptacles: tuple[str, ...]
    num_classes: int
    lam: float
    looked: np.ndarray | None = None  # (R,) L_r (None: no task yet)
    found: np.ndarray | None = None  # (R, C) F_rc
    n: int = 0

    def __post_init__(self) -> None:
        """Validate λ and the shapes; empty evidence when none is given."""
        self.lam = check_lam(self.lam)
        if len(set(self.receptacles)) != len(self.receptacles):
            raise ValueError(f"receptacle names repeat: {self.receptacles}")
        shape = (len(self.receptacles), self.num_classes)
        self.looked = np.zeros(shape[0]) if self.looked is None else np.asarray(self.looked, dtype=np.float64)
        self.found = np.zeros(shape) if self.found is None else np.asarray(self.found, dtype=np.float64)
        if self.looked.shape != shape[:1] or self.found.shape != shape:
            raise ValueError(f"evidence shapes {self.looked.shape} and {self.found.shape}, expected {shape[:1]} "
                             f"and {shape}")
        if (self.found > self.looked[:, None] + 1e-9).any() or (self.found < 0).any():
            raise ValueError("a class cannot be found more often than its place was looked at")

    def index(self, names: Iterable[str]) -> np.ndarray:
        """Row indices of receptacles by name; ValueError naming an unknown one."""
        rows = {name: i for i, name in enumerate(self.receptacles)}
        try:
            return np.array([rows[n] for n in names], dtype=np.int64)
        except KeyError as exc:
            raise ValueError(f"unknown receptacle {exc.args[0]!r}; known: {', '.join(self.receptacles)}") from None

    def add(self, looked: Iterable[str], found: dict[str, Iterable[int]]) -> None:
        """Fold one finished task in: the receptacles it looked at, and per receptacle the classes found there
        (a receptacle not looked at may hold nothing found)."""
        rows = self.index(looked)
        l_task = np.zeros(len(self.receptacles))
        l_task[rows] = 1.0
        f_task = np.zeros_like(self.found)
        for name, classes in found.items():
            r = int(self.index([name])[0])
            if not l_task[r]:
                raise ValueError(f"{name}: classes found where the task did not look")
            for c in classes:
                if not 0 < int(c) < self.num_classes:
                    raise ValueError(f"class id {c} outside 1..{self.num_classes - 1}")
                f_task[r, int(c)] = 1.0
        keep = 1.0 - self.lam
        self.looked = keep * self.looked + l_task
        self.found = keep * self.found + f_task
        self.n += 1

    def add_record(self, found: Mapping[str, Iterable[int]] | None) -> None:
        """Fold in one finished task given by its record: each receptacle it looked at, with the classes found
        there (None: a task that looked nowhere)."""
        self.add(list(found or {}), dict(found or {}))

    def presence(self, prior: np.ndarray) -> np.ndarray:
        """(R, C) posterior mean p_rc that a receptacle holds a class in a task, from the prior π (R, C)."""
        prior = np.asarray(prior, dtype=np.float64)
        if prior.shape != self.found.shape or (prior < 0).any() or (prior > 1).any():
            raise ValueError(f"prior must be (R, C) = {self.found.shape} in [0, 1], got {prior.shape}")
        return (self.found + PRIOR_TASKS * prior) / (self.looked[:, None] + PRIOR_TASKS)


def found_record(found: object, receptacles: Sequence[str], num_classes: int) -> dict[str, list[int]]:
    """A task's record of where it looked and what it found there (receptacle name -> class ids, every looked
    receptacle a key), checked: ValueError naming what is wrong."""
    if not isinstance(found, Mapping):
        raise ValueError(f"found must map receptacle names to class ids, got {type(found).__name__}")
    known = set(receptacles)
    unknown = sorted(str(name) for name in found if name not in known)
    if unknown:
        raise ValueError(f"found names unknown receptacles {unknown[:5]}; known: {', '.join(receptacles)}")
    out: dict[str, list[int]] = {}
    for name, classes in found.items():
        if not isinstance(classes, list) or len(classes) > num_classes \
                or not all(isinstance(c, int) and not isinstance(c, bool) and 0 < c < num_classes for c in classes):
            raise ValueError(f"found.{name}: a list of at most {num_classes} class ids in 1..{num_classes - 1}")
        out[str(name)] = sorted(set(classes))
    return out


def evidence_of(receptacles: Sequence[str], num_classes: int, lam: float,
                tasks: Iterable[Mapping[str, Iterable[int]] | None]) -> PlaceEvidence:
    """The evidence after a home's finished tasks in order, each given by where it looked and what it found there
    (`found_record`; None: a task that looked nowhere, e.g. one stored before tasks kept the record)."""
    evidence = PlaceEvidence(tuple(receptacles), num_classes, lam)
    for found in tasks:
        evidence.add_record(found)
    return evidence


def log_likelihood(evidence: PlaceEvidence, prior: np.ndarray) -> float:
    """Log-likelihood of the evidence (decayed counts as binomial trials) if each place held its class at the
    prior's rate: how well the prior explains what this home has shown."""
    p = np.clip(np.asarray(prior, dtype=np.float64), CLIP, 1.0 - CLIP)
    empty = evidence.looked[:, None] - evidence.found
    return float((evidence.found * np.log(p) + empty * np.log(1.0 - p)).sum())


def habit_weight(evidence: PlaceEvidence, habits: np.ndarray, anywhere: np.ndarray) -> float:
    """The chance that a home keeps its things where homes in general do (`habits`, per place and class) rather
    than anywhere (`anywhere`), by how well each explains its evidence (even odds before any task)."""
    gap = log_likelihood(evidence, anywhere) - log_likelihood(evidence, habits)
    return float(1.0 / (1.0 + np.exp(np.clip(gap, -50.0, 50.0))))


def pooled_presence(evidence: PlaceEvidence, anywhere: np.ndarray) -> np.ndarray:
    """(R, C) presence if the home keeps things anywhere: per class one rate at every receptacle the prior lets
    hold it, pooled over them all (their evidence under the prior's rate)."""
    anywhere = np.asarray(anywhere, dtype=np.float64)
    holds = anywhere > 0.0
    looked = (evidence.looked[:, None] * holds).sum(axis=0)
    found = (evidence.found * holds).sum(axis=0)
    rate = (found + PRIOR_TASKS * anywhere.max(axis=0, initial=0.0)) / (looked + PRIOR_TASKS)
    return np.where(holds, rate[None, :], 0.0)


def mixed_presence(evidence: PlaceEvidence, habits: np.ndarray, anywhere: np.ndarray) -> tuple[np.ndarray, float]:
    """(R, C) presence averaged over two accounts of a home, by `habit_weight`: it keeps its things where homes
    in general do (each place its own rate: its evidence under the habits' prior) or anywhere (one pooled rate
    per class: `pooled_presence`); and the weight of the first. A home that shows its things anywhere is not
    judged by what other homes do, nor are its places told apart by chance finds."""
    weight = habit_weight(evidence, habits, anywhere)
    return weight * evidence.presence(habits) + (1.0 - weight) * pooled_presence(evidence, anywhere), weight


def miss_chance(rates: Iterable[float]) -> float:
    """The chance that at least one of some places holds the class, each with its own rate."""
    return float(1.0 - np.prod([1.0 - float(r) for r in rates]))


def miss_probability(presence: np.ndarray, cls_id: int, unseen: Sequence[int]) -> float:
    """P_miss: the chance that at least one of the receptacles not yet seen (rows) holds the class."""
    return miss_chance(np.asarray(presence, dtype=np.float64)[np.asarray(unseen, dtype=np.int64), cls_id])


def may_stop(presence: np.ndarray, cls_id: int, unseen: Sequence[int], risk: float) -> bool:
    """Whether a count or an existence "no" may end its search now: P_miss within the risk accepted."""
    if not 0.0 <= risk < 1.0:
        raise ValueError(f"risk must be in [0, 1), got {risk}")
    return miss_probability(presence, cls_id, unseen) <= risk


def must_see(presence: dict[str, float], risk: float) -> set[str]:
    """The fewest places, most likely first, that must be seen before the rest are unlikely enough to leave
    (their P_miss within the risk): where the search heads first so that early stop can end it."""
    left = sorted(presence, key=lambda name: -presence[name])
    chosen: set[str] = set()
    while left and miss_chance(presence[n] for n in left) > risk:
        chosen.add(left.pop(0))
    return chosen
