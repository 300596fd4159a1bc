"""`iqa compare`: two configurations' answers and steps on the tasks both ran, per job, and what differs."""

from __future__ import annotations

import json
from dataclasses import asdict

import pytest

from iqa.evaluation.records import EPISODES_FILE, Episode
from iqa.evaluation.side_by_side import (
    CompareError,
    comparison_markdown,
    differences,
    job_rows,
    only_config,
    pair_episodes,
)
from support.stack import iqa

ORACLE, LEARNED = "λ=1 ES=off thesis", "λ=1 ES=off thesis learned"


def episode(config: str, index: int, steps: int, answer: str = "yes", home: str = "home_025",
            split: str = "reordered") -> Episode:
    return Episode(config, split, home, index, "existence", answer, "yes", steps, 1.0, 10.0, False)


def runs() -> tuple[list[Episode], list[Episode]]:
    """An oracle run of three jobs and a learned run of two of them, one answer wrong."""
    oracle = [episode(ORACLE, 0, 60), episode(ORACLE, 1, 40), episode(ORACLE, 0, 50, home="home_026"),
              episode(ORACLE, 0, 90, split="static")]
    learned = [episode(LEARNED, 0, 70), episode(LEARNED, 1, 30, answer="no"), episode(LEARNED, 0, 50, home="home_026"),
               episode(LEARNED, 5, 10)]  # a task the oracle run has not: left out
    return oracle, learned


def test_jobs_pair_the_common_tasks_and_count_right_answers_and_steps() -> None:
    oracle, learned = runs()
    pairs = pair_episodes(learned, oracle, LEARNED, ORACLE)
    assert [(a.home, a.index) for a, _ in pairs] == [("home_025", 0), ("home_025", 1), ("home_026", 0)]
    rows = job_rows(pairs)
    assert [(r.home, r.tasks, r.right_a, r.right_b, r.steps_a, r.steps_b) for r in rows] == \
        [("home_025", 2, 1, 2, 50.0, 50.0), ("home_026", 1, 1, 1, 50.0, 50.0)]
    [diff] = differences(pairs)
    assert (diff.home, diff.index, diff.answer_a, diff.answer_b, diff.steps_a) == ("home_025", 1, "no", "yes", 30)
    text = comparison_markdown(pairs, "learned", "oracle")
    assert "| **reordered all** | **2 / 3 (0.667)** | 50.0 | **3 / 3 (1.000)** | 50.0 |" in text
    assert "- reordered home_025 t1 (existence, truth yes): learned no in 30 steps, oracle yes in 40" in text


def test_a_configuration_is_named_or_the_run_has_one_only() -> None:
    oracle, learned = runs()
    assert only_config(learned, None) == LEARNED
    assert only_config(oracle + learned, ORACLE) == ORACLE
    with pytest.raises(CompareError, match="more than one configuration; the run has: λ=1 ES=off thesis, "):
        only_config(oracle + learned, None)
    with pytest.raises(CompareError, match="no configuration 'λ=0.5'"):
        only_config(oracle, "λ=0.5")
    with pytest.raises(CompareError, match="no task in common"):
        pair_episodes(oracle, learned[3:], ORACLE, LEARNED)


def test_the_command_compares_two_run_folders_and_refuses_a_malformed_one(tmp_path) -> None:
    oracle, learned = runs()
    for name, eps in (("oracle", oracle), ("learned", learned)):
        (tmp_path / name).mkdir()
        (tmp_path / name / EPISODES_FILE).write_text(json.dumps([asdict(e) for e in eps]))
    ok = iqa("compare", str(tmp_path / "learned"), str(tmp_path / "oracle"), "--label-a", "learned")
    assert ok.returncode == 0, ok.stderr
    assert "| split, home | learned right | learned mean steps | λ=1 ES=off thesis right |" in ok.stdout
    assert "1 answer differs:" in ok.stdout and "home_026" in ok.stdout
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / EPISODES_FILE).write_text("[{\"config\": 1}]")
    bad = iqa("compare", str(tmp_path / "bad"), str(tmp_path / "oracle"))
    assert bad.returncode != 0 and "not a bench run's episodes" in bad.stderr
    missing = iqa("compare", str(tmp_path / "nowhere"))
    assert missing.returncode != 0 and "not an iqa bench output folder" in missing.stderr
