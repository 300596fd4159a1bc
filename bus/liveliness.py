"""Which of the stack's processes are alive: their liveliness tokens, watched with history."""

from __future__ import annotations

import threading
import time
from typing import TYPE_CHECKING, Any

import zenoh

from schemas import registry

if TYPE_CHECKING:
    from bus.session import Bus


class TokenWatch:
    """Tracks which processes' liveliness tokens are up, and every loss since this watch began."""

    def __init__(self, bus: Bus, expected: list[str] | tuple[str, ...]) -> None:
        self.expected = set(expected)
        self.alive: set[str] = set()
        self.changed = threading.Condition()
        self._losses: list[str] = []  # names in the order their tokens went away
        prefix = registry.liveliness_prefix(bus.settings.domain, bus.settings.robot)
        self._sub = bus.session.liveliness().declare_subscriber(prefix, self._on_token, history=True)

    def _on_token(self, sample: Any) -> None:
        name = str(sample.key_expr).rsplit("/", 1)[-1]
        with self.changed:
            if sample.kind == zenoh.SampleKind.PUT:
                self.alive.add(name)
            elif name in self.alive:
                self.alive.discard(name)
                self._losses.append(name)
            self.changed.notify_all()

    def mark(self) -> int:
        """A point in the history of losses, for `lost_since`."""
        with self.changed:
            return len(self._losses)

    def lost_since(self, mark: int, wait: float = 0.0) -> list[str]:
        """The expected processes whose tokens went away after `mark` (each once, in order), or are missing now;
        waits up to `wait` s for one (a dead process's query ends a moment before its token does)."""
        with self.changed:
            self.changed.wait_for(lambda: len(self._losses) > mark or not self.expected <= self.alive, timeout=wait)
            gone = [n for n in dict.fromkeys(self._losses[mark:]) if n in self.expected]
            return gone + sorted(self.expected - self.alive - set(gone))

    def wait_all(self, timeout: float) -> set[str]:
        """Wait until every expected token is up; returns the ones still missing."""
        deadline = time.monotonic() + timeout
        with self.changed:
            while not self.expected <= self.alive:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self.changed.wait(left)
            return self.expected - self.alive

    def close(self) -> None:
        """Undeclare the liveliness subscriber."""
        self._sub.undeclare()
