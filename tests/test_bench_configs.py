"""Choosing which benchmark configurations run (`iqa bench --only`)."""

from __future__ import annotations

import pytest

from iqa.evaluation.bench import default_configs, learned_configs, select_configs
from stack import iqa


def test_select_configs_by_kind() -> None:
    configs = default_configs() + learned_configs()
    assert [c.name for c in select_configs(configs, ["oracle"])] == ["oracle floor"]
    learned = select_configs(configs, ["learned"])
    assert learned and all(c.perception == "learned" for c in learned)
    baseline = select_configs(configs, ["baseline"])
    assert {c.decay_lambda for c in baseline} == {1.0} and all(c.agent != "oracle" for c in baseline)
    memory = select_configs(configs, ["memory"])
    assert memory and all(c.decay_lambda < 1.0 for c in memory)
    assert len(select_configs(configs, ["baseline", "memory", "oracle"])) == len(configs)
    with pytest.raises(ValueError, match="unknown configuration kinds"):
        select_configs(configs, ["everything"])


def test_bench_rejects_an_unknown_kind() -> None:
    run = iqa("bench", "--suite", "smoke", "--only", "baseline,nonsense", timeout=300)
    assert run.returncode != 0
    assert "unknown configuration kinds ['nonsense']" in run.stdout + run.stderr
