"""The on-disk store of door approach searches."""

from __future__ import annotations

import pytest

from services.planner import approach_store


@pytest.fixture
def store(tmp_path, monkeypatch):
    """A store in a fresh folder."""
    monkeypatch.setenv(approach_store.ENV_DIR, str(tmp_path))
    return tmp_path


def test_round_trip_and_keys(store) -> None:
    assert approach_store.load("scene", 0.41, "fridge") is None
    approach_store.save("scene", 0.41, "fridge", ((1.0, 2.0, 0.5), 1.2, ""))
    approach_store.save("scene", 0.41, "cabinet_0", (None, None, "cabinet_0: no base pose"))
    assert approach_store.load("scene", 0.41, "fridge") == ((1.0, 2.0, 0.5), 1.2, "")
    assert approach_store.load("scene", 0.41, "cabinet_0") == (None, None, "cabinet_0: no base pose")
    assert approach_store.load("other scene", 0.41, "fridge") is None
    assert approach_store.load("scene", 0.36, "fridge") is None
    assert len(list(store.glob("*.json"))) == 2 and not list(store.glob("*.tmp"))


def test_garbage_is_ignored_with_a_warning(store, caplog) -> None:
    approach_store.save("scene", 0.41, "fridge", ((1.0, 2.0, 0.5), 1.2, ""))
    (path,) = store.glob("*.json")
    path.write_text("{not json")
    assert approach_store.load("scene", 0.41, "fridge") is None
    assert "unreadable approach cache entry" in caplog.text
    path.write_text('{"pose": [1, 2], "angle": 1.0, "reason": ""}')
    assert approach_store.load("scene", 0.41, "fridge") is None


def test_off(monkeypatch) -> None:
    monkeypatch.setenv(approach_store.ENV_DIR, "off")
    approach_store.save("scene", 0.41, "fridge", ((1.0, 2.0, 0.5), 1.2, ""))
    assert approach_store.load("scene", 0.41, "fridge") is None
