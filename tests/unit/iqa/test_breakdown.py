"""The bench's breakdown of steps against the baseline (by task position, type and answer) and its wrong answers."""

from __future__ import annotations

import pytest

from iqa.evaluation.breakdown import breakdown_tables, compare, position_block
from iqa.evaluation.records import Episode, Summary
from iqa.evaluation.report import baselines_of

BASE, MEM = "λ=1 ES=off thesis", "λ=0.25 ES=on thesis"


def episode(config: str, index: int, steps: int, answer: str = "yes", truth: str = "yes", kind: str = "existence",
            split: str = "reordered", home: str = "home_025") -> Episode:
    return Episode(config, split, home, index, kind, answer, truth, steps, 1.0, 10.0, config == MEM and steps < 50)


def test_position_blocks_follow_the_first_tasks_without_early_stop() -> None:
    assert [position_block(i, 4) for i in (0, 3, 4, 15, 16, 31)] == \
        ["tasks 0–3", "tasks 0–3", "tasks 4–15", "tasks 4–15", "tasks 16+", "tasks 16+"]


def test_compare_pairs_each_task_with_the_baseline_s() -> None:
    eps = [episode(BASE, 0, 100), episode(MEM, 0, 100),
           episode(BASE, 5, 100, kind="counting", truth="2", answer="2"),
           episode(MEM, 5, 40, kind="counting", truth="2", answer="1"),
           episode(MEM, 6, 10),  # no baseline episode: left out
           episode(BASE, 5, 999, split="static")]  # another split: left out
    rows = {r.group: r for r in compare(eps, MEM, BASE, "reordered", 4)}
    assert list(rows) == ["all", "tasks 0–3", "tasks 4–15", "counting 2", "existence yes"]
    assert rows["all"].tasks == 2 and rows["all"].baseline_steps == 100 and rows["all"].steps == 70
    assert rows["all"].change == pytest.approx(-0.3)
    assert (rows["tasks 4–15"].baseline_right, rows["tasks 4–15"].right) == (1, 0)


def test_tables_list_the_wrong_answers_and_pick_the_baseline_of_the_same_perception() -> None:
    def summary(config: str, lam: float, perception: str = "oracle") -> Summary:
        return Summary(config, "reordered", lam, lam < 1, "thesis", perception, "160x120", 2, 1.0, {}, 1.0, 1.0, 1.0,
                       0.0, None)

    summaries = [summary(BASE, 1.0), summary(MEM, 0.25), summary("oracle floor", 1.0),
                 summary(BASE + " learned", 1.0, "learned"), summary(MEM + " learned", 0.25, "learned")]
    assert baselines_of(summaries) == {("reordered", MEM): BASE, ("reordered", MEM + " learned"): BASE + " learned"}
    eps = [episode(BASE, 4, 90), episode(MEM, 4, 30, answer="no")]
    text = breakdown_tables(eps, baselines_of(summaries), 4)
    assert "| all | 1 | 90.0 | 30.0 | -67% | 1 | 0 |" in text
    assert "| reordered | λ=0.25 ES=on thesis | home_025 | 4 | existence | yes | no | 30 | yes |" in text
