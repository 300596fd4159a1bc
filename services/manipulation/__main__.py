"""Entry point of the manipulation service process."""

from __future__ import annotations

from iqa.node import idle_setup, run_node
from iqa.settings import load_settings
from services.manipulation.settings import ManipulationSettings


def main() -> None:
    """Run the manipulation node (arm primitives with placo IK)."""
    run_node("manipulation", load_settings(ManipulationSettings), idle_setup("arm primitives with placo IK"))


if __name__ == "__main__":
    main()
