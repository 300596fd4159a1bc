"""Entry point of the router process (`python -m bus.router_main`)."""

from __future__ import annotations

import logging
import os

from bus.node import configure_logging
from bus.router import RouterRefused, run_router
from bus.settings import BusSettings, RouterSettings, load_settings

# Exit code for a refusal: the process manager must not restart a router that will only be refused again.
REFUSED = 2


def main() -> None:
    """Run the Zenoh router with the bus settings from the environment (IQA_BUS_...)."""
    configure_logging()
    settings: BusSettings = load_settings(RouterSettings).bus
    try:
        run_router(settings)
    except RouterRefused as exc:
        logging.getLogger("bus.router").error("%s", exc)
        os._exit(REFUSED)
    os._exit(0)


if __name__ == "__main__":
    main()
