"""The Zenoh router of the stack: a router-mode session listening on the configured endpoint."""

from __future__ import annotations

import logging
import signal
import threading

import zenoh

from bus.session import session_config
from bus.settings import BusSettings

log = logging.getLogger(__name__)


def run_router(settings: BusSettings, stop: threading.Event | None = None) -> None:
    """Run the router until SIGTERM/SIGINT (or `stop` is set)."""
    stop = stop or threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    session = zenoh.open(session_config(settings, router=True))
    log.info("zenoh router %s listening on %s", session.info.zid(), settings.endpoint)
    try:
        stop.wait()
    finally:
        session.close()
        log.info("router stopped")
