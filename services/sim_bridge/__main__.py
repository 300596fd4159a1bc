"""Entry point of the sim_bridge service process."""

from __future__ import annotations

from iqa.node import idle_setup, run_node
from iqa.settings import ServiceSettings, load_settings


def main() -> None:
    """Run the sim_bridge node."""
    run_node("sim_bridge", load_settings(ServiceSettings), idle_setup("sim"))


if __name__ == "__main__":
    main()
