"""Entry point of the manipulation service process."""

from __future__ import annotations

from bus.node import run_node
from bus.settings import load_settings
from services.manipulation.node import setup
from services.manipulation.settings import ManipulationSettings


def main() -> None:
    """Run the manipulation node."""
    settings = load_settings(ManipulationSettings)
    run_node("manipulation", settings, setup(settings))


if __name__ == "__main__":
    main()
