"""Shared fixtures: a free loopback endpoint and an in-process Zenoh router."""

from __future__ import annotations

import threading
from collections.abc import Iterator

import pytest

from bus.session import session_config
from bus.settings import BusSettings
from support.endpoints import free_endpoint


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
