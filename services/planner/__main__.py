"""Entry point of the planner service process."""

from __future__ import annotations

from bus.node import run_node
from bus.settings import load_settings
from services.planner.node import setup
from services.planner.settings import PlannerSettings


def main() -> None:
    """Run the planner node."""
    settings = load_settings(PlannerSettings)
    run_node("planner", settings, setup(settings))


if __name__ == "__main__":
    main()
