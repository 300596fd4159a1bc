"""The source files trained weights depend on: the network, its input, its targets, its loss and its frames."""

from __future__ import annotations

from pathlib import Path

from world.versioned import source_digest

ROOT = Path(__file__).resolve().parents[2]
TRAINING_SOURCES = (
    "services/perception/learned/model.py", "services/perception/learned/preprocess.py",
    "services/perception/learned/decode.py", "iqa/training/targets.py", "iqa/training/loss.py",
    "iqa/training/frames.py",
)


def code_version() -> str:
    """A short hash of the sources that define the network, its input and targets, its loss and its data."""
    return source_digest(ROOT, TRAINING_SOURCES, 12)
