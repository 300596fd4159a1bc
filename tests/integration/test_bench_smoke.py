"""A smoke run of `iqa bench` on one home's first reordered task: the baseline, one λ with early stop, the oracle
floor, and the baseline and λ=0.5 with early stop again through the learned detector; then the task replayed from
the memory it started with (a later task's replay from a fuller memory: tests/unit/iqa/test_bench_memories.py)."""

from __future__ import annotations

import json

import pytest

from support.stack import iqa

pytestmark = pytest.mark.integration


@pytest.mark.timeout(2700)
def test_bench_smoke_writes_results_tables_and_plots(tmp_path) -> None:
    out = tmp_path / "bench"
    run = iqa("bench", "--suite", "smoke", "--perception", "both", "--homes", "home_001", "--splits", "reordered",
               "--tasks-per-home", "1", "--out", str(out), "--workers", "2", timeout=1800)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    results = json.loads((out / "results.json").read_text())
    configs = {(c["split"], c["config"]) for c in results["configurations"]}
    assert {("reordered", "oracle floor"), ("reordered", "λ=1 ES=off thesis"),
            ("reordered", "λ=1 ES=off thesis learned"), ("reordered", "λ=0.5 ES=on thesis learned")} <= configs
    assert {c["perception"] for c in results["configurations"]} == {"oracle", "learned"}
    cameras = {(c["perception"], c["camera"]) for c in results["configurations"]}
    assert cameras == {("oracle", "160x120 at 5 Hz"), ("learned", "320x240 at 2.5 Hz")}
    for c in results["configurations"]:
        assert c["episodes"] == 1 and 0.0 <= c["accuracy"] <= 1.0 and c["mean_steps"] >= 1
        assert set(c["accuracy_by_type"]) == {"existence", "counting", "contains"}
    oracle = next(c for c in results["configurations"] if c["config"] == "oracle floor")
    baseline = next(c for c in results["configurations"] if c["config"] == "λ=1 ES=off thesis")
    assert oracle["mean_steps"] <= baseline["mean_steps"]
    tables = (out / "tables.md").read_text()
    assert "| configuration |" in tables
    assert "### reordered: λ=0.5 ES=on thesis against λ=1 ES=off thesis" in tables and "### wrong answers" in tables
    assert (out / "accuracy_steps_vs_lambda.png").read_bytes()[:4] == b"\x89PNG"
    assert results["meta"]["episodes_per_second"] > 0
    stores = sorted(p.name for p in (out / "memory").glob("*.sqlite"))
    assert {"reordered--lambda0.5-ESon-thesis.sqlite", "reordered--lambda0.5-ESon-thesis-learned.sqlite"} <= set(stores)
    assert any(p.read_bytes()[:4] == b"\x89PNG" for p in out.glob("memorial_reordered_lambda0.5-ESon-thesis_*.png"))
    # a task run again from the memory it started with (the run's dataset and memorial store)
    episodes = json.loads((out / "episodes.json").read_text())
    first = next(e for e in episodes if e["config"] == "λ=0.5 ES=on thesis" and e["split"] == "reordered")
    again = iqa("replay", str(out), "--split", "reordered", "--home", first["home"], "--task", str(first["index"]),
                "--config", "λ=0.5 ES=on thesis", timeout=900)
    assert again.returncode == 0, again.stdout[-2000:] + again.stderr[-2000:]
    replayed = json.loads(again.stdout.strip().splitlines()[-1])
    assert (replayed["config"], replayed["home"], replayed["index"], replayed["truth"]) == \
        (first["config"], first["home"], first["index"], first["truth"])
    assert replayed["steps"] >= 1 and "episode " in again.stderr  # the planner's log
