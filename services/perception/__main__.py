"""Entry point of the perception service process."""

from __future__ import annotations

from bus.node import run_node
from bus.settings import load_settings
from services.perception.node import setup
from services.perception.settings import PerceptionSettings


def main() -> None:
    """Run the perception node."""
    settings = load_settings(PerceptionSettings)
    run_node("perception", settings, setup(settings))


if __name__ == "__main__":
    main()
