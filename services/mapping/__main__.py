"""Entry point of the mapping service process."""

from __future__ import annotations

from bus.node import run_node
from bus.settings import load_settings
from services.mapping.node import setup
from services.mapping.settings import MappingSettings


def main() -> None:
    """Run the mapping node."""
    settings = load_settings(MappingSettings)
    run_node("mapping", settings, setup(settings))


if __name__ == "__main__":
    main()
