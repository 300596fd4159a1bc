"""Published results (`docs/results/*.json`): every committed file follows the schema, every results block of
docs/results.md says what `iqa results table` makes of its files now, and a bench run's results.json publishes
to a valid file (a malformed one gets a clear error)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from iqa.evaluation.published import (
    FORMAT,
    RESULTS_DIR,
    RESULTS_DOC,
    VERSION,
    PublishError,
    git_commit,
    load_results,
    marked_blocks,
    parse_results,
    publish,
    results_path,
    stale_blocks,
    table_of,
)
from iqa.evaluation.records import Episode, Summary
from iqa.evaluation.report import write_outputs
from support.stack import iqa

BASE, MEM = "λ=1 ES=off thesis", "λ=0.5 ES=on thesis"


def test_every_published_file_follows_the_schema() -> None:
    problems = []
    for path in sorted(RESULTS_DIR.glob("*.json")):
        try:
            published = load_results(path)
        except PublishError as exc:
            problems.append(str(exc))
            continue
        if published.version != VERSION:
            problems.append(f"{path}: version {published.version}")
    assert not problems, "\n".join(problems)


def test_the_docs_quote_the_published_files_as_they_are() -> None:
    problems = stale_blocks(RESULTS_DOC.read_text(), RESULTS_DIR, "docs/results.md")
    assert not problems, "\n".join(problems)


def _fake_run(out: Path, **meta_changes) -> Path:
    """A tiny run's outputs as `iqa bench` writes them: a baseline and a memory row on one split."""
    def summary(config: str, lam: float, early_stop_rate: float) -> Summary:
        return Summary(config, "static", lam, lam < 1, "thesis", "oracle", "160x120 at 5 Hz", 2, 0.5,
                       {"existence": 1.0, "counting": 0.0, "contains": float("nan")}, 41.5, 41.5, 12.25,
                       early_stop_rate, None, 3.0)

    episodes = [Episode(config, "static", "home_001", i, kind, answer, truth, 40 + i, 12.0, 80.0, False)
                for config in (BASE, MEM)
                for i, (kind, answer, truth) in enumerate([("existence", "yes", "yes"), ("counting", "1", "2")])]
    meta = {"command": "iqa bench --suite smoke", "date": "2026-12-22", "machine": "x86_64, 2 cpus",
            "dataset_seed": 0, "episodes": 4, "seconds": 3.0, "episodes_per_second": 1.333, "failed_jobs": [],
            "suite": "smoke", "reproduce": "iqa bench --suite smoke --homes home_001 --out /tmp/run",
            "commit": "0123456789abcdef0123456789abcdef01234567-dirty", "date_utc": "2026-12-22", **meta_changes}
    write_outputs(out, [summary(BASE, 1.0, 0.0), summary(MEM, 0.5, 0.5)], episodes, meta)
    return out


def test_a_run_publishes_to_a_valid_file_whose_tables_the_docs_can_quote(tmp_path: Path) -> None:
    run = _fake_run(tmp_path / "run")
    folder = tmp_path / "results"
    path = publish(run, "smoke-oracle", folder)
    assert path == folder / "smoke-oracle.json"
    data = json.loads(path.read_text())
    assert (data["format"], data["version"]) == (FORMAT, VERSION)
    row = data["rows"][1]
    assert {k: row[k] for k in ("suite", "split", "perception", "camera", "lambda", "early_stop", "memory_mode",
                                "episodes", "mean_steps", "early_stop_rate", "date", "config")} == \
        {"suite": "smoke", "split": "static", "perception": "oracle", "camera": "160x120 at 5 Hz", "lambda": 0.5,
         "early_stop": True, "memory_mode": "thesis", "episodes": 2, "mean_steps": 41.5, "early_stop_rate": 0.5,
         "date": "2026-12-22", "config": MEM}
    assert row["accuracy"] == {"existence": 1.0, "counting": 0.0, "contains": None, "overall": 0.5}
    assert row["steps_by_position"] == {"tasks 0–3": 40.5}  # from the run's episodes (40 and 41 steps)
    assert row["command"] == "iqa bench --suite smoke --homes home_001 --out /tmp/run"
    assert row["commit"].endswith("-dirty")
    assert load_results(path).rows[1].decay_lambda == 0.5
    table = table_of([path])
    assert "**smoke suite, static split**" in table
    assert "| oracle | λ=0.5 ES=on thesis | 160x120 at 5 Hz | 2 | 1.000 | 0.000 | – | 0.500 | 41.5 | 0.50 |" in table
    assert "`smoke-oracle.json`: `iqa bench --suite smoke --homes home_001 --out /tmp/run` (commit 0123456" in table
    # the docs quote it between markers; a number changed in the docs (or the file) is caught
    doc = f"# Results\n\n<!-- results:begin smoke-oracle.json -->\n{table}<!-- results:end -->\n"
    assert [b.names for b in marked_blocks(doc)] == [("smoke-oracle.json",)]
    assert stale_blocks(doc, folder) == []
    stale = stale_blocks(doc.replace("| 41.5 | 0.50 |", "| 40.0 | 0.50 |"), folder, "results.md")
    assert len(stale) == 1 and stale[0].startswith("results.md:3: the block of smoke-oracle.json differs")
    assert "no such file" in stale_blocks(doc.replace("smoke-oracle.json -->", "gone.json -->"), folder)[0].lower()


def test_a_table_from_the_command_equals_the_block_the_docs_embed(tmp_path: Path) -> None:
    path = publish(_fake_run(tmp_path / "run"), "fake", tmp_path)
    plain = iqa("results", "table", str(path))
    assert plain.returncode == 0, plain.stderr
    assert plain.stdout == table_of([path])
    block = iqa("results", "table", "--block", str(path))
    assert block.returncode == 0, block.stderr
    assert stale_blocks(block.stdout, tmp_path) == [] and len(marked_blocks(block.stdout)) == 1


@pytest.mark.parametrize(("meta", "message"), [
    ({"commit": None}, "recorded no commit"),
    ({"suite": None, "reproduce": None}, "recorded no suite, reproduce"),
    ({"failed_jobs": ["static home_001: RuntimeError: boom"]}, "1 jobs of the run failed"),
])
def test_a_run_that_cannot_be_published_says_why(tmp_path: Path, meta: dict, message: str) -> None:
    run = _fake_run(tmp_path / "run", **meta)
    with pytest.raises(PublishError, match=message):
        publish(run, "x", tmp_path / "results")
    assert not (tmp_path / "results").exists()


def test_malformed_files_get_a_clear_error(tmp_path: Path) -> None:
    (tmp_path / "results.json").write_text("{not json")
    with pytest.raises(PublishError, match="results.json: not JSON"):
        publish(tmp_path, "x", tmp_path / "out")
    (tmp_path / "results.json").write_text('{"configurations": []}')
    with pytest.raises(PublishError, match="not an iqa bench results.json"):
        publish(tmp_path, "x", tmp_path / "out")
    with pytest.raises(PublishError, match="results name is letters"):
        results_path("../elsewhere")
    good = json.loads(publish(_fake_run(tmp_path / "run"), "ok", tmp_path).read_text())
    del good["rows"][0]["commit"]
    with pytest.raises(PublishError, match=r"bad\.json: not a published results file .*: rows\.0\.commit: Field "
                                           "required"):
        parse_results(json.dumps(good), "bad.json")
    good["rows"][0] |= {"commit": "0123456", "early_stop": "yes"}
    with pytest.raises(PublishError, match=r"rows\.0\.early_stop"):
        parse_results(json.dumps(good), "bad.json")
    assert len(parse_results(json.dumps(good["rows"][1:]), "list.json").rows) == 1  # a bare list of rows
    (tmp_path / "bad.json").write_text(json.dumps({"format": "other", "version": 1, "rows": []}))
    run = iqa("results", "table", str(tmp_path / "bad.json"))
    assert run.returncode != 0 and "bad.json: not a published results file" in run.stderr
    run = iqa("results", "publish", str(tmp_path / "nowhere"), "x")
    assert run.returncode != 0 and "is " in run.stderr and "an iqa bench output folder?" in run.stderr


@pytest.mark.parametrize(("doc", "message"), [
    ("<!-- results:begin a.json -->\n| x |\n", "has no <!-- results:end -->"),
    ("<!-- results:begin a.json -->\n<!-- results:begin b.json -->\n<!-- results:end -->\n", "begins inside"),
    ("text\n<!-- results:end -->\n", "without a begin marker"),
    ("<!-- results:begin -->\n<!-- results:end -->\n", "results:begin NAME.json"),
])
def test_malformed_markers_are_refused(doc: str, message: str) -> None:
    with pytest.raises(PublishError, match=message):
        marked_blocks(doc)


def test_the_commit_names_this_checkout() -> None:
    commit = git_commit()
    assert commit is not None and len(commit.removesuffix("-dirty")) == 40
