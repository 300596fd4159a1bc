"""A smoke run of `iqa bench`: two homes, two tasks each, the baseline, one λ with early stop, the oracle floor,
and the baseline and λ=0.5 with early stop again through the learned detector."""

from __future__ import annotations

import json

import pytest

from stack import iqa

pytestmark = pytest.mark.integration


@pytest.mark.timeout(1800)
def test_bench_smoke_writes_results_tables_and_plots(tmp_path) -> None:
    out = tmp_path / "bench"
    run = iqa("bench", "--suite", "smoke", "--perception", "both", "--out", str(out), "--workers", "2", timeout=1800)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    results = json.loads((out / "results.json").read_text())
    configs = {(c["split"], c["config"]) for c in results["configurations"]}
    assert {("reordered", "oracle floor"), ("static", "λ=1 ES=off thesis"), ("reordered", "λ=1 ES=off thesis learned"),
            ("static", "λ=0.5 ES=on thesis learned")} <= configs
    assert {c["perception"] for c in results["configurations"]} == {"oracle", "learned"}
    for c in results["configurations"]:
        assert c["episodes"] == 4 and 0.0 <= c["accuracy"] <= 1.0 and c["mean_steps"] >= 1
        assert set(c["accuracy_by_type"]) == {"existence", "counting", "contains"}
    oracle = next(c for c in results["configurations"] if c["config"] == "oracle floor" and c["split"] == "static")
    baseline = next(c for c in results["configurations"] if c["config"].startswith("λ=1 ") and c["split"] == "static")
    assert oracle["mean_steps"] <= baseline["mean_steps"]
    tables = (out / "tables.md").read_text()
    assert "| configuration |" in tables
    assert "### reordered: λ=0.5 ES=on thesis against λ=1 ES=off thesis" in tables and "### wrong answers" in tables
    assert (out / "accuracy_steps_vs_lambda.png").read_bytes()[:4] == b"\x89PNG"
    assert results["meta"]["episodes_per_second"] > 0
