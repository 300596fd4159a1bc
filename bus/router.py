"""The Zenoh router of the stack: a router-mode session listening on the configured endpoint."""

from __future__ import annotations

import logging
import signal
import threading

import zenoh

from bus import security
from bus.credentials import CredentialsError
from bus.session import remote_interfaces, session_config
from bus.settings import BusSettings

log = logging.getLogger(__name__)


class RouterRefused(RuntimeError):
    """The router will not listen with these settings (an open endpoint beyond loopback, bad credentials)."""


def open_router(settings: BusSettings) -> zenoh.Session:
    """Check the endpoint's exposure, then open the router session (warning at every start if it is open)."""
    secure = settings.secure_dir is not None
    try:
        refusal = security.exposure_error(settings.endpoint, secure, settings.insecure)
        if refusal is not None:
            raise RouterRefused(refusal)
        if (warning := security.insecure_warning(settings.endpoint, secure)) is not None:
            log.warning("%s", warning)
        cfg = session_config(settings, router=True)
    except (security.SecurityError, CredentialsError, OSError, ValueError) as exc:
        raise RouterRefused(str(exc)) from None
    try:
        return zenoh.open(cfg)
    except zenoh.ZError as exc:
        raise RouterRefused(f"cannot listen on {settings.endpoint}: {exc}") from None


def run_router(settings: BusSettings, stop: threading.Event | None = None) -> None:
    """Run the router until SIGTERM/SIGINT (or `stop` is set)."""
    stop = stop or threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    session = open_router(settings)
    how = ("mutual TLS, a password per role and access control" if settings.secure_dir is not None
           else "no authentication")
    log.info("zenoh router %s listening on %s with %s", session.info.zid(), settings.endpoint, how)
    log.info("lossless on %s; samples to subscribers on %s drop under congestion",
             ", ".join(settings.lossless_interfaces), ", ".join(remote_interfaces(settings)) or "no other interface")
    try:
        stop.wait()
    finally:
        session.close()
        log.info("router stopped")
