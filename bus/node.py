"""The thin process shell around a service core: settings, bus, liveliness token, clean shutdown."""

from __future__ import annotations

import logging
import os
import signal
import threading
from collections.abc import Callable
from typing import Any

from bus.session import Bus
from bus.settings import ServiceSettings, log_settings
from schemas import registry
from schemas.registry import TopicName
from schemas.types import new

log = logging.getLogger(__name__)

Setup = Callable[[Bus, threading.Event], Callable[[], None] | None]

# Exit code of a process that cannot start (a corrupt store, a bad scene file): the process manager keeps it down.
CANNOT_START = 3


def configure_logging() -> None:
    """Log lines with time, process and level to stderr (level from IQA_LOG_LEVEL)."""
    logging.basicConfig(
        level=os.environ.get("IQA_LOG_LEVEL", "INFO").upper(),
        format="%(asctime)s %(processName)s %(name)s %(levelname)s %(message)s",
    )


def stamp_now() -> Any:
    """A builtin_interfaces/Time of the wall clock (for status messages only)."""
    import time

    ns = time.time_ns()
    return new("builtin_interfaces/msg/Time", sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def publish_state(bus: Bus, state: str, detail: str) -> None:
    """Publish this process's state on the status topic."""
    header = new("std_msgs/msg/Header", stamp=stamp_now(), frame_id="")
    msg = new(registry.SERVICE_STATE, header=header, service=bus.process, state=state, detail=detail)
    bus.publisher(TopicName.STATUS).publish(msg)


def run_node(process: str, settings: ServiceSettings, setup: Setup) -> None:
    """Run one service process until SIGTERM/SIGINT: set up, declare alive, wait, tear down."""
    configure_logging()
    log_settings(settings)
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    bus = Bus(settings.bus, process)  # no router yet: an error, and the process manager tries again
    teardown, code = None, 0
    try:
        try:
            teardown = setup(bus, stop)
            bus.declare_alive()
        except Exception as exc:  # noqa: BLE001 - whatever stops the start is the reason shown
            log.exception("cannot start: %s", exc)
            code = CANNOT_START
        else:
            log.info("%s is up", process)
            stop.wait()
    finally:
        log.info("%s stopping", process)
        if teardown is not None:
            teardown()
        bus.close()
    # zenoh's threads can keep a finished interpreter alive; leave at once.
    os._exit(code)
