"""Two configurations' episodes on the same tasks side by side (from one run or two): right answers and mean
steps per (split, home) job, and the tasks whose answers differ."""

from __future__ import annotations

import statistics
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from iqa.evaluation.records import Episode

class CompareError(ValueError):
    """The episodes cannot be compared as asked (a configuration missing, no task in common)."""


@dataclass(frozen=True)
class JobRow:
    """One (split, home) job's tasks answered by both configurations."""

    split: str
    home: str
    tasks: int
    right_a: int
    right_b: int
    steps_a: float
    steps_b: float


@dataclass(frozen=True)
class Difference:
    """A task the two configurations answered differently."""

    split: str
    home: str
    index: int
    type: str
    truth: str
    answer_a: str
    answer_b: str
    steps_a: int
    steps_b: int


def only_config(episodes: Iterable[Episode], asked: str | None) -> str:
    """The configuration asked for, or the run's only one (CompareError naming the run's configurations)."""
    names = sorted({e.config for e in episodes})
    if asked is not None and asked in names:
        return asked
    if asked is None and len(names) == 1:
        return names[0]
    what = f"no configuration {asked!r}" if asked is not None else "more than one configuration"
    raise CompareError(f"{what}; the run has: {', '.join(names) or 'no episodes'}")


def pair_episodes(a: Sequence[Episode], b: Sequence[Episode], config_a: str, config_b: str
                  ) -> list[tuple[Episode, Episode]]:
    """The two configurations' episodes of the tasks both answered, in split, home, task order."""
    of_a = {(e.split, e.home, e.index): e for e in a if e.config == config_a}
    of_b = {(e.split, e.home, e.index): e for e in b if e.config == config_b}
    common = sorted(of_a.keys() & of_b.keys())
    if not common:
        raise CompareError(f"{config_a!r} and {config_b!r} answered no task in common")
    return [(of_a[k], of_b[k]) for k in common]


def job_rows(pairs: Sequence[tuple[Episode, Episode]]) -> list[JobRow]:
    """Right answers and mean steps of each (split, home) job, in the pairs' order."""
    jobs: dict[tuple[str, str], list[tuple[Episode, Episode]]] = {}
    for ea, eb in pairs:
        jobs.setdefault((ea.split, ea.home), []).append((ea, eb))
    return [JobRow(split, home, len(items), sum(ea.answer == ea.truth for ea, _ in items),
                   sum(eb.answer == eb.truth for _, eb in items), statistics.fmean(ea.steps for ea, _ in items),
                   statistics.fmean(eb.steps for _, eb in items))
            for (split, home), items in jobs.items()]


def differences(pairs: Sequence[tuple[Episode, Episode]]) -> list[Difference]:
    """The tasks whose answers differ between the two configurations."""
    return [Difference(ea.split, ea.home, ea.index, ea.type, ea.truth, ea.answer, eb.answer, ea.steps, eb.steps)
            for ea, eb in pairs if ea.answer != eb.answer]


def _total(rows: Sequence[JobRow], split: str) -> JobRow:
    """The rows of one split ("" for all) as one, steps weighted by tasks."""
    chosen = [r for r in rows if not split or r.split == split]
    tasks = sum(r.tasks for r in chosen)
    return JobRow(split or "both", "all", tasks, sum(r.right_a for r in chosen), sum(r.right_b for r in chosen),
                  sum(r.steps_a * r.tasks for r in chosen) / tasks, sum(r.steps_b * r.tasks for r in chosen) / tasks)


def comparison_markdown(pairs: Sequence[tuple[Episode, Episode]], label_a: str, label_b: str) -> str:
    """Markdown: a table of the jobs with totals per split and overall, then the differing answers."""
    rows = job_rows(pairs)
    splits = list(dict.fromkeys(r.split for r in rows))
    totals = [_total(rows, s) for s in splits] + ([_total(rows, "")] if len(splits) > 1 else [])
    lines = [f"| split, home | {label_a} right | {label_a} mean steps | {label_b} right | {label_b} mean steps |",
             "|---|---|---|---|---|"]
    for r in [*rows, *totals]:
        bold = "**" if r.home == "all" else ""
        lines.append(f"| {bold}{r.split} {r.home}{bold} | {bold}{r.right_a} / {r.tasks} ({r.right_a / r.tasks:.3f})"
                     f"{bold} | {r.steps_a:.1f} | {bold}{r.right_b} / {r.tasks} ({r.right_b / r.tasks:.3f}){bold} "
                     f"| {r.steps_b:.1f} |")
    diff = differences(pairs)
    verb = "answer differs" if len(diff) == 1 else "answers differ"
    lines += ["", f"{len(diff)} {verb}:" if diff else "No answer differs."]
    for d in diff:
        lines.append(f"- {d.split} {d.home} t{d.index} ({d.type}, truth {d.truth}): {label_a} {d.answer_a} in "
                     f"{d.steps_a} steps, {label_b} {d.answer_b} in {d.steps_b}")
    return "\n".join(lines) + "\n"
