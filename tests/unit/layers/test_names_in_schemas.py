"""Topic and service names are spelled in `schemas/registry.py` only: code names them through TopicName/ServiceName."""

from __future__ import annotations

import re
from pathlib import Path

from schemas import registry

ROOT = Path(__file__).resolve().parents[3]
SOURCES = ("bus", "world", "services", "iqa", "benchmarks")
# Names that are also frame ids, rerun entity paths or ordinary words ("odom" is a frame too): not checked.
SHARED_WORDS = {"odom", "tf", "clock", "status"}


def test_no_topic_or_service_name_is_spelled_outside_the_registry() -> None:
    names = (set(registry.TOPICS) | set(registry.SERVICES)) - SHARED_WORDS
    alternatives = "|".join(re.escape(n) for n in sorted(names))
    pattern = re.compile(r"""(?<![A-Za-z0-9_])(["'])(""" + alternatives + r""")\1""")
    found = []
    for top in SOURCES:
        for path in sorted((ROOT / top).rglob("*.py")):
            for number, line in enumerate(path.read_text().splitlines(), 1):
                if pattern.search(line):
                    found.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert found == []


def test_the_name_enums_are_the_registry() -> None:
    assert set(registry.TopicName) == set(registry.TOPICS)
    assert set(registry.ServiceName) == set(registry.SERVICES)
