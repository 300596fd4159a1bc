"""Entry point of the sim_bridge service process."""

from __future__ import annotations

from bus.node import run_node
from bus.settings import load_settings
from services.sim_bridge.node import setup
from services.sim_bridge.settings import SimBridgeSettings


def main() -> None:
    """Run the sim_bridge node (DART world, sensors, controllers)."""
    settings = load_settings(SimBridgeSettings)
    run_node("sim_bridge", settings, setup(settings))


if __name__ == "__main__":
    main()
