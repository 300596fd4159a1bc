"""Habits: softening toward uniform and uniform habits over the receptacles an object fits."""

from __future__ import annotations

import pytest

from world.habits import soften_habits, uniform_habits
from world.kitchen import generate_kitchen
from world.vocabulary import OBJECT_CLASSES


def test_soften_and_uniform_habits() -> None:
    scene = generate_kitchen(0, "k0")
    same = soften_habits(scene.habits, 1.0)
    assert all(same[c] == pytest.approx(scene.habits[c]) for c in OBJECT_CLASSES)
    flat = soften_habits(scene.habits, 0.0)
    for cls, dist in flat.items():
        assert set(dist) == set(scene.habits[cls])
        assert all(p == pytest.approx(1.0 / len(dist)) for p in dist.values())
    half = soften_habits(scene.habits, 0.5)
    for dist in half.values():
        assert sum(dist.values()) == pytest.approx(1.0)
    uni = uniform_habits(scene)
    assert set(uni) == set(OBJECT_CLASSES)
    assert all(sum(d.values()) == pytest.approx(1.0) for d in uni.values())
    assert len(uni["egg"]) == len(scene.receptacles)
    with pytest.raises(ValueError):
        soften_habits(scene.habits, 1.5)
