"""Entry point of the router process (`python -m bus.router_main`)."""

from __future__ import annotations

import os

from bus.node import configure_logging
from bus.router import run_router
from bus.settings import BusSettings, RouterSettings, load_settings


def main() -> None:
    """Run the Zenoh router with the bus settings from the environment (IQA_ROUTER_...)."""
    configure_logging()
    settings: BusSettings = load_settings(RouterSettings).bus
    run_router(settings)
    os._exit(0)


if __name__ == "__main__":
    main()
