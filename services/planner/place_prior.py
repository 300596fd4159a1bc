"""What homes in general hold where: per class, its presence in each receptacle kind and in any receptacle, fit
on the training homes' tasks (`iqa train place-prior`) and read by the planner as the prior of place evidence."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from world.vocabulary import CLASS_NAMES, OBJECT_CLASSES, class_id

PLACE_PRIOR_FORMAT = "memorial-iqa/place-prior"
DEFAULT_PLACE_PRIOR = Path(__file__).with_name("place_prior.json")


class PlacePriorError(ValueError):
    """A place prior file that cannot be read, with the reason."""


def _rates(values: dict[str, float], what: str) -> dict[str, float]:
    bad = {k: v for k, v in values.items() if not (math.isfinite(v) and 0.0 <= v <= 1.0)}
    if bad:
        raise ValueError(f"{what}: rates must lie in [0, 1], got {bad}")
    return values


class PlacePrior(BaseModel):
    """Presence rates of the object classes: per receptacle kind, and in any receptacle (a home that keeps
    things anywhere); with where they were fit."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    format: str = PLACE_PRIOR_FORMAT
    kinds: dict[str, dict[str, float]]  # class -> receptacle kind -> share of those receptacles holding it
    anywhere: dict[str, float]  # class -> share of all receptacles holding it
    source: dict[str, str | int] = Field(default_factory=dict)  # the dataset and homes it was fit on

    @field_validator("format")
    @classmethod
    def _format(cls, v: str) -> str:
        if v != PLACE_PRIOR_FORMAT:
            raise ValueError(f"not a place prior (format {v!r}, expected {PLACE_PRIOR_FORMAT!r})")
        return v

    @field_validator("kinds")
    @classmethod
    def _kinds(cls, v: dict[str, dict[str, float]]) -> dict[str, dict[str, float]]:
        unknown = sorted(set(v) - set(OBJECT_CLASSES))
        if unknown:
            raise ValueError(f"unknown object classes {unknown}")
        return {c: _rates(rates, c) for c, rates in v.items()}

    @field_validator("anywhere")
    @classmethod
    def _anywhere(cls, v: dict[str, float]) -> dict[str, float]:
        unknown = sorted(set(v) - set(OBJECT_CLASSES))
        if unknown:
            raise ValueError(f"unknown object classes {unknown}")
        return _rates(v, "anywhere")

    def tables(self, kinds: list[str]) -> tuple[np.ndarray, np.ndarray]:
        """(R, C) presence rates of receptacles of these kinds by the kind's habits, and anywhere (a class or a
        kind the prior never saw: 0)."""
        habits = np.zeros((len(kinds), len(CLASS_NAMES)))
        anywhere = np.zeros_like(habits)
        for cls, rates in self.kinds.items():
            c = class_id(cls)
            habits[:, c] = [rates.get(kind, 0.0) for kind in kinds]
            anywhere[:, c] = self.anywhere.get(cls, 0.0)
        return habits, anywhere


def load_place_prior(path: str | Path = DEFAULT_PLACE_PRIOR) -> PlacePrior:
    """The prior in a file; PlacePriorError naming the file and what is wrong."""
    path = Path(path)
    try:
        return PlacePrior.model_validate(json.loads(path.read_text()))
    except FileNotFoundError:
        raise PlacePriorError(f"{path}: no place prior (fit one with `iqa train place-prior`)") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise PlacePriorError(f"{path}: unreadable ({exc})") from None
    except ValidationError as exc:
        raise PlacePriorError(f"{path}: {exc.errors()[0]['msg']}") from None
