"""Shared fixtures: an in-process Zenoh router on a free loopback endpoint, the bridge's default settings and scene."""

from __future__ import annotations

import threading
from collections.abc import Iterator

import pytest

from bus.session import session_config
from bus.settings import BusSettings
from services.sim_bridge.settings import SimBridgeSettings
from support.endpoints import free_endpoint
from world.scene import Scene, load_scene


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Modules with real processes first, then those with slow tests, then the rest (order kept otherwise):
    the two workers take modules in this order, so the long ones start early and the quick ones fill the end."""
    rank: dict[str, int] = {}
    for item in items:
        mine = 0 if item.get_closest_marker("integration") else 1 if item.get_closest_marker("slow") else 2
        rank[item.module.__name__] = min(mine, rank.get(item.module.__name__, 2))
    items.sort(key=lambda item: rank[item.module.__name__])


@pytest.fixture
def bus_settings() -> Iterator[BusSettings]:
    """Bus settings pointing at a fresh in-process router on loopback."""
    import zenoh

    settings = BusSettings(endpoint=free_endpoint())
    router = zenoh.open(session_config(settings, router=True))
    try:
        yield settings
    finally:
        router.close()


@pytest.fixture
def stop_event() -> Iterator[threading.Event]:
    """An event set at teardown."""
    ev = threading.Event()
    yield ev
    ev.set()


@pytest.fixture(scope="module")
def settings() -> SimBridgeSettings:
    """Default settings of the bridge."""
    return SimBridgeSettings()


@pytest.fixture(scope="module")
def scene(settings: SimBridgeSettings) -> Scene:
    """The default scene."""
    return load_scene(settings.scene_file)
