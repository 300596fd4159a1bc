"""Habits: where each object class tends to be kept in a home, as distributions over its receptacles."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from world.objects import fits_region
from world.scene import Habits, Receptacle, Scene
from world.vocabulary import OBJECT_CLASSES

# Relative plausibility of each receptacle class per object class (absent = never there).
HABIT_PRIORS: dict[str, dict[str, float]] = {
    "spoon": {"cabinet": 4, "sink": 3, "table top": 2, "garbage can": 0.3},
    "potato": {"cabinet": 3, "fridge": 1.5, "stove burner": 1.5, "table top": 1, "sink": 1,
               "garbage can": 0.3},
    "fork": {"cabinet": 4, "sink": 3, "table top": 2, "garbage can": 0.3},
    "plate": {"cabinet": 4, "table top": 3, "sink": 2, "microwave": 1, "garbage can": 0.2},
    "egg": {"fridge": 5, "stove burner": 1.5, "table top": 1, "microwave": 0.3, "garbage can": 0.3},
    "tomato": {"fridge": 4, "table top": 2, "sink": 1, "cabinet": 0.5, "garbage can": 0.3},
    "bowl": {"cabinet": 4, "table top": 2, "sink": 2, "microwave": 1, "garbage can": 0.2},
    "lettuce": {"fridge": 5, "sink": 1.5, "table top": 1, "garbage can": 0.3},
    "apple": {"table top": 3, "fridge": 3, "cabinet": 0.5, "garbage can": 0.3},
    "knife": {"cabinet": 4, "sink": 2, "table top": 2, "stove burner": 0.5, "garbage can": 0.3},
    "container": {"fridge": 3, "cabinet": 3, "microwave": 1.5, "table top": 1, "garbage can": 0.3},
    "bread": {"table top": 3, "cabinet": 3, "microwave": 0.7, "stove burner": 0.5, "garbage can": 0.3},
    "mug": {"cabinet": 4, "table top": 2, "sink": 2, "microwave": 1, "garbage can": 0.2},
}
DOMINANT_RANGE = (0.56, 0.89)
GARBAGE_MAX = 0.05


def _p(x: float) -> float:
    """A probability rounded to 4 decimals, as stored in scene files."""
    return round(float(x), 4)


def allowed_receptacles(scene: Scene, cls: str) -> list[str]:
    """Receptacles of a scene where an object of class `cls` fits."""
    return [r.name for r in scene.receptacles if fits_region(cls, r.size)]


def _class_habit(rng: np.random.Generator, cls: str, recs: list[Receptacle]) -> dict[str, float]:
    """A peaked distribution over the plausible receptacles of one object class."""
    prior = HABIT_PRIORS[cls]
    cands = [r for r in recs if r.kind in prior and fits_region(cls, r.size)]
    dom_kinds = sorted({r.kind for r in cands if r.kind != "garbage can"}, key=list(prior).index)
    if not dom_kinds:
        raise ValueError(f"no receptacle can hold a {cls}")
    w = np.array([prior[k] for k in dom_kinds], float)
    kind = dom_kinds[int(rng.choice(len(dom_kinds), p=w / w.sum()))]
    of_kind = [r for r in cands if r.kind == kind]
    dominant = of_kind[int(rng.integers(len(of_kind)))]
    rest = [r for r in cands if r.name != dominant.name]
    p_dom = float(rng.uniform(*DOMINANT_RANGE))
    out = {dominant.name: 0.0}
    if rest:
        k = min(len(rest), int(rng.integers(2, 5)))
        wr = np.array([prior[r.kind] for r in rest], float)
        chosen = sorted(rng.choice(len(rest), size=k, replace=False, p=wr / wr.sum()))
        mass = _spread(rng.gamma(2.0, size=k) * wr[chosen], 1.0 - p_dom,
                       [rest[i].kind == "garbage can" for i in chosen])
        for idx, m in zip(chosen, mass, strict=True):
            out[rest[idx].name] = _p(max(float(m), 0.001))
    out[dominant.name] = _p(1.0 - sum(v for n, v in out.items() if n != dominant.name))
    return out


def _spread(weights: np.ndarray, total: float, garbage: list[bool]) -> np.ndarray:
    """Split `total` in proportion to `weights`, capping garbage-can shares; the excess goes to the rest."""
    mass = total * weights / weights.sum()
    cap = np.array(garbage)
    if cap.any() and not cap.all():
        excess = np.clip(mass[cap] - GARBAGE_MAX, 0.0, None).sum()
        mass[cap] = np.minimum(mass[cap], GARBAGE_MAX)
        mass[~cap] += excess * mass[~cap] / mass[~cap].sum()
    return mass


def sample_habits(rng: np.random.Generator, receptacles: list[Receptacle]) -> Habits:
    """Habits of one home: per object class a peaked distribution over receptacles."""
    return {cls: _class_habit(rng, cls, receptacles) for cls in OBJECT_CLASSES}


def soften_habits(habits: Mapping[str, Mapping[str, float]], firmness: float) -> Habits:
    """Mix each class toward uniform over its listed receptacles (firmness 1 = unchanged, 0 = uniform)."""
    if not 0.0 <= firmness <= 1.0:
        raise ValueError(f"firmness must be in 0..1 (got {firmness:g})")
    out: Habits = {}
    for cls, dist in habits.items():
        n = len(dist)
        out[cls] = {r: firmness * p + (1.0 - firmness) / n for r, p in dist.items()}
    return out


def uniform_habits(scene: Scene) -> Habits:
    """Uniform habits: each class equally likely in every receptacle it fits."""
    out: Habits = {}
    for cls in OBJECT_CLASSES:
        names = allowed_receptacles(scene, cls)
        out[cls] = {n: 1.0 / len(names) for n in names}
    return out
