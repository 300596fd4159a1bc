"""Entry point of the planner service process."""

from __future__ import annotations

from iqa.node import idle_setup, run_node
from iqa.settings import load_settings
from services.planner.settings import PlannerSettings


def main() -> None:
    """Run the planner node (the question service)."""
    run_node("planner", load_settings(PlannerSettings), idle_setup("the question service"))


if __name__ == "__main__":
    main()
