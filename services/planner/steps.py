"""Episode length as IQA counts it: primitive steps, navigation per 0.25 m moved and per 90° turned."""

from __future__ import annotations

import math

STEP_DISTANCE = 0.25  # m of travel per navigation step
STEP_TURN = math.pi / 2  # rad of turning per navigation step
MAX_STEPS = 1000


def navigation_steps(distance: float, turned: float) -> int:
    """Steps of one navigation primitive (at least 1 if it moved at all)."""
    n = math.ceil(distance / STEP_DISTANCE - 1e-9) + round(turned / STEP_TURN)
    return max(int(n), 1 if distance > 1e-3 or turned > 1e-3 else 0)
