"""Where a configuration's steps and misses come from: its episode lengths against the memoryless baseline's on
the same tasks, by position in the home's task sequence and by question type and answer, and its wrong answers.
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from iqa.evaluation.records import Episode


@dataclass(frozen=True)
class Row:
    """One group of tasks answered by both a configuration and its baseline."""

    group: str
    tasks: int
    baseline_steps: float
    steps: float
    baseline_right: int
    right: int

    @property
    def change(self) -> float:
        """Relative change of the mean episode length (-0.4: 40% fewer steps)."""
        return self.steps / self.baseline_steps - 1.0 if self.baseline_steps else 0.0


def position_block(index: int, first: int) -> str:
    """A task position's block: the first `first` (before early stop may fire), the rest up to 15, then on."""
    if index < first:
        return f"tasks 0–{first - 1}"
    return f"tasks {first}–15" if index < 16 else "tasks 16+"


def answer_group(ep: Episode) -> str:
    """The question type and its true answer ("counting 2", "existence no")."""
    return f"{ep.type} {ep.truth}"


def compare(episodes: Sequence[Episode], config: str, baseline: str, split: str, first: int) -> list[Row]:
    """Rows for all tasks, each position block and each type and answer of one split, where both ran."""
    base = {(e.home, e.index): e for e in episodes if e.config == baseline and e.split == split}
    pairs = [(base[e.home, e.index], e) for e in episodes
             if e.config == config and e.split == split and (e.home, e.index) in base]
    blocks: dict[str, list[tuple[Episode, Episode]]] = {}
    answers: dict[str, list[tuple[Episode, Episode]]] = {}
    for b, c in sorted(pairs, key=lambda p: p[0].index):
        blocks.setdefault(position_block(b.index, first), []).append((b, c))
        answers.setdefault(answer_group(b), []).append((b, c))
    groups = {"all": pairs, **blocks, **dict(sorted(answers.items()))}
    return [row(name, items) for name, items in groups.items() if items]


def row(group: str, pairs: Sequence[tuple[Episode, Episode]]) -> Row:
    """Mean steps and right answers of (baseline, configuration) episode pairs."""
    return Row(group, len(pairs), statistics.fmean(b.steps for b, _ in pairs),
               statistics.fmean(c.steps for _, c in pairs), sum(b.answer == b.truth for b, _ in pairs),
               sum(c.answer == c.truth for _, c in pairs))


def wrong_answers(episodes: Sequence[Episode]) -> list[Episode]:
    """The episodes answered wrong, by split, configuration, home and task."""
    return sorted((e for e in episodes if e.answer != e.truth), key=lambda e: (e.split, e.config, e.home, e.index))


def breakdown_tables(episodes: Sequence[Episode], baselines: dict[tuple[str, str], str], first: int) -> str:
    """Markdown: per (split, configuration) with a baseline (`baselines`), its rows; then the wrong answers."""
    lines = []
    for (split, config), baseline in baselines.items():
        rows = compare(episodes, config, baseline, split, first)
        if not rows:
            continue
        lines += [f"\n### {split}: {config} against {baseline}\n",
                  "| group | tasks | baseline steps | steps | change | right (baseline) | right |",
                  "|---|---|---|---|---|---|---|"]
        lines += [f"| {r.group} | {r.tasks} | {r.baseline_steps:.1f} | {r.steps:.1f} | {100 * r.change:+.0f}% | "
                  f"{r.baseline_right} | {r.right} |" for r in rows]
    wrong = wrong_answers(episodes)
    lines += ["\n### wrong answers\n", "| split | configuration | home | task | question | truth | answer | steps | "
              "early stop |", "|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {e.split} | {e.config} | {e.home} | {e.index} | {e.type} | {e.truth} | {e.answer} | {e.steps} | "
              f"{'yes' if e.early_stop else 'no'} |" for e in wrong]
    if not wrong:
        lines.append("| – | – | – | – | – | – | – | – | – |")
    return "\n".join(lines) + "\n"
