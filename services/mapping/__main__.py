"""Entry point of the mapping service process."""

from __future__ import annotations

from iqa.node import idle_setup, run_node
from iqa.settings import load_settings
from services.mapping.settings import MappingSettings


def main() -> None:
    """Run the mapping node (odometry, occupancy, semantic and memorial maps)."""
    run_node("mapping", load_settings(MappingSettings), idle_setup("odometry, occupancy, semantic and memorial maps"))


if __name__ == "__main__":
    main()
