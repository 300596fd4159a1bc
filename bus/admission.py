"""What a subscriber admits from the bus: stamps checked against the simulation's clock, refusals counted.

A sample from the future is refused, not trusted; every refusal is counted by reason and logged (the first of
each kind, then every hundredth), so that a flood of hostile samples neither passes nor floods the log.
"""

from __future__ import annotations

import logging
import math
from collections import Counter


class StampGate:
    """Refuses stamps that are negative, not finite, or ahead of the last /clock by more than `max_lead` s."""

    def __init__(self, max_lead: float) -> None:
        self.max_lead = max_lead
        self.clock: float | None = None

    def on_clock(self, t: float) -> bool:
        """Take the simulation's latest time (it may go back: a reset restarts it); whether it went back."""
        if not (math.isfinite(t) and t >= 0):
            return False
        back = self.clock is not None and t < self.clock
        self.clock = t
        return back

    def refusal(self, t: float) -> str | None:
        """Why a stamp is refused, or None."""
        if not math.isfinite(t) or t < 0:
            return "stamp not finite or negative"
        if self.clock is not None and t > self.clock + self.max_lead:
            return "stamp ahead of /clock"
        return None

    def went_back_before(self, t: float) -> bool:
        """Whether the clock now reads earlier than `t` (the simulation was reset since a sample stamped t)."""
        return self.clock is not None and self.clock < t


def drop_stamped_after(pending: dict[float, object], t: float) -> None:
    """Forget what waits under a stamp later than t (after a reset the old run's samples are stale)."""
    for stale in [s for s in pending if s > t]:
        del pending[stale]


class Refusals(Counter):
    """Refused samples by reason, logged to `log` the first time of each reason and every hundredth after."""

    def __init__(self, log: logging.Logger) -> None:
        super().__init__()
        self.log = log

    def add(self, reason: str) -> None:
        """Count one refusal."""
        self[reason] += 1
        if self[reason] % 100 == 1:
            self.log.warning("refused %s (%d so far)", reason, self[reason])
