"""Entry point of the perception service process."""

from __future__ import annotations

from iqa.node import idle_setup, run_node
from iqa.settings import load_settings
from services.perception.settings import PerceptionSettings


def main() -> None:
    """Run the perception node (detections from camera frames)."""
    run_node("perception", load_settings(PerceptionSettings), idle_setup("detections from camera frames"))


if __name__ == "__main__":
    main()
