"""The error of a motion the arm cannot make from a base pose."""

from __future__ import annotations


class Unreachable(RuntimeError):
    """A motion the arm cannot make from the given base pose (the message says what and where); `reached`
    is the door angle a door plan got to before failing (-1 if it failed before moving the door)."""

    def __init__(self, message: str, reached: float = -1.0) -> None:
        super().__init__(message)
        self.reached = reached
