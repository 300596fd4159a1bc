"""The stack's state as the bus tells it: each process's latest status message (for a remote `iqa status`)."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

from bus.session import Bus, ReceivedSample
from schemas.registry import TopicName


@dataclass(frozen=True)
class ProcessState:
    """What a process last said about itself on the status topic."""

    state: str
    detail: str


def latest_states(bus: Bus, expected: list[str], wait: float = 3.0) -> dict[str, ProcessState]:
    """The latest status of each process (the topic's late-join cache), waiting up to `wait` s for all."""
    states: dict[str, ProcessState] = {}
    changed = threading.Condition()

    def on_status(sample: ReceivedSample) -> None:
        with changed:
            states[sample.msg.service] = ProcessState(sample.msg.state, sample.msg.detail)
            changed.notify_all()

    sub = bus.subscribe(TopicName.STATUS, on_status)
    deadline = time.monotonic() + wait
    with changed:
        while not set(expected) <= set(states) and (left := deadline - time.monotonic()) > 0:
            changed.wait(left)
        found = dict(states)
    sub.close()
    return found
