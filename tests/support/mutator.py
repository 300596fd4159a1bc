"""A seeded mutator of bus messages: well-formed CDR with hostile values, and truncated or bit-flipped payloads.

It starts from a real sample of each topic (so every mutant is of the right type and mostly plausible) and
changes one to three leaves: numbers to NaN, ±inf, 1e308 or 0; arrays to empty, huge or non-finite; stamps to
0, the far future or the past; frames to unknown names; quaternions to zero or unnormalised; image sizes to
ones their data does not fit. A mutant the type cannot hold (an int out of range) is drawn again.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Iterator
from typing import Any

import numpy as np

from schemas.types import encode

HOSTILE_FLOATS = (float("nan"), float("inf"), float("-inf"), 1e308, -1e308, 0.0, -1.0)
HOSTILE_INTS = (0, 1, 2**31 - 1, 2**32 - 1, -1)
HOSTILE_STRINGS = ("", "no_such_frame", "map", "x" * 10_000)
HUGE = 1_000_000  # elements of a huge array (8 MB of float64: under the bus's message bound)
FAR_FUTURE = 2**31 - 1


def _leaves(msg: Any, path: tuple[str, ...] = ()) -> Iterator[tuple[tuple[str, ...], Any]]:
    """(path, value) of every field, nested ones included (lists of messages: their first element)."""
    for field in dataclasses.fields(msg):
        if field.name.startswith("__"):
            continue
        value = getattr(msg, field.name)
        here = (*path, field.name)
        if dataclasses.is_dataclass(value):
            yield here, value
            yield from _leaves(value, here)
        elif isinstance(value, list) and value and dataclasses.is_dataclass(value[0]):
            yield here, value
            yield from _leaves(value[0], (*here, "0"))
        else:
            yield here, value


def _set(msg: Any, path: tuple[str, ...], value: Any) -> None:
    target = msg
    for part in path[:-1]:
        target = target[int(part)] if part.isdigit() else getattr(target, part)
    setattr(target, path[-1], value)


def _hostile(rng: np.random.Generator, path: tuple[str, ...], value: Any) -> Any:
    """A hostile replacement for one leaf."""
    name = path[-1]
    if type(value).__name__.endswith("__msg__Time"):  # a stamp: zero, far future, or back in the past
        return dataclasses.replace(value, sec=int(rng.choice([0, FAR_FUTURE, max(value.sec - 100, 0)])),
                                   nanosec=int(rng.choice([0, 999_999_999])))
    if type(value).__name__.endswith("__msg__Quaternion"):
        x, y, z, w = rng.choice([(0.0, 0.0, 0.0, 0.0), (2.0, 0.0, 0.0, 0.0), (np.nan, 0.0, 0.0, 1.0)])
        return dataclasses.replace(value, x=x, y=y, z=z, w=w)
    if isinstance(value, np.ndarray):
        kind = rng.integers(4)
        if kind == 0:
            return value[:0]
        if kind == 1 and value.dtype.kind == "f":
            return np.full(value.shape, rng.choice(HOSTILE_FLOATS), dtype=value.dtype)
        if kind == 2 and rng.random() < 0.1:
            return np.zeros(HUGE, dtype=value.dtype)
        return value[: max(len(value) // 3, 1)] if len(value) else value
    if isinstance(value, list):
        return [] if rng.random() < 0.5 else value * 50
    if isinstance(value, bool):
        return not value
    if isinstance(value, float):
        return float(rng.choice(HOSTILE_FLOATS))
    if isinstance(value, int):
        if name in ("height", "width", "step"):
            return int(rng.choice([0, 1, value * 2 + 1, 65535]))
        return int(rng.choice(HOSTILE_INTS))
    if isinstance(value, str):
        return str(rng.choice(HOSTILE_STRINGS))
    return value


def well_formed(rng: np.random.Generator, base: Any, type_name: str, tries: int = 20) -> bytes:
    """CDR of `base` (a decoded message of `type_name`) with one to three leaves made hostile."""
    leaves = [path for path, _ in _leaves(base)]
    for _ in range(tries):
        msg = copy.deepcopy(base)
        for i in rng.choice(len(leaves), size=min(int(rng.integers(1, 4)), len(leaves)), replace=False):
            path = leaves[int(i)]
            current = msg
            try:
                for part in path:
                    current = current[int(part)] if part.isdigit() else getattr(current, part)
                _set(msg, path, _hostile(rng, path, current))
            except (AttributeError, IndexError, TypeError):
                continue  # the leaf went away with an earlier change in this mutant
        try:
            return encode(msg, type_name)
        except Exception:  # noqa: BLE001 - a value this type cannot hold: draw again
            continue
    return encode(base, type_name)


def damaged(rng: np.random.Generator, payload: bytes) -> bytes:
    """A valid payload cut short or with a few bits flipped."""
    if rng.random() < 0.5 or len(payload) < 2:
        return payload[: int(rng.integers(0, max(len(payload), 1)))]
    raw = bytearray(payload)
    for _ in range(int(rng.integers(1, 9))):
        i = int(rng.integers(len(raw)))
        raw[i] ^= 1 << int(rng.integers(8))
    return bytes(raw)
