"""How a base or arm command ended: shared by the bus client and the planner's executors."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Motion:
    """Success, message, the sim time it ended (s), and for the base the distance and angle covered."""

    success: bool
    message: str
    end_time: float
    distance: float = 0.0
    turned: float = 0.0
