"""How a base or arm command ended: shared by the bus client and the planner's executors."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Motion:
    """Success, message, the sim time it ended (s), for the base the distance and angle covered, and for a
    door primitive the angle the door was left at (also when it failed: a door may stop short of its goal)."""

    success: bool
    message: str
    end_time: float
    distance: float = 0.0
    turned: float = 0.0
    door_angle: float = 0.0
