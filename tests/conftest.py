"""Shared fixtures: a free loopback endpoint and an in-process Zenoh router."""

from __future__ import annotations

import socket
import threading
from collections.abc import Iterator

import pytest

from bus.session import session_config
from bus.settings import BusSettings


def free_endpoint() -> str:
    """A TCP endpoint on loopback whose port is free now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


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
