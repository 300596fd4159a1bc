"""Resuming a stopped `iqa bench` run: finished jobs kept, stopped ones run again from their first task, and
runs of another plan refused."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from iqa.evaluation import memories
from iqa.evaluation.dataset import generate_dataset
from iqa.evaluation.memories import TaskMap
from iqa.evaluation.records import Config, Episode
from iqa.evaluation.resume import ResumeError, finished_jobs, forget_unfinished, load_plan, plan_of, save_plan
from services.mapping.store import MemoryStore
from support.stack import iqa
from world.grid import GridSpec

SPEC = GridSpec(0.0, 0.0, 0.1, 4, 3)


def _episode(cfg: Config, split: str, home: str, index: int) -> Episode:
    return Episode(cfg.name, split, home, index, "existence", "yes", "yes", 10, 1.0, 5.0, False)


def _task_map(cfg: Config, split: str, home: str, index: int) -> TaskMap:
    probs = np.full((3, 4, 3), 1 / 3, np.float32)
    return TaskMap(cfg.name, split, home, index, "Is there an apple in the room?", "apple", probs,
                   np.ones((3, 4), bool), SPEC)


def test_a_job_is_finished_only_with_all_its_episodes_and_memory_maps(tmp_path: Path) -> None:
    ds = generate_dataset(0, train_homes=1, test_homes=2, tasks_per_home=2)
    homes = [h.name for h in ds.homes if h.split == "test"]
    base, memory = Config(1.0, False), Config(0.5, True)
    configs = [base, memory]
    tasks = {h: [t.index for t in ds.splits["reordered"] if t.home == h] for h in homes}
    full, cut = homes
    episodes = [_episode(c, "reordered", h, i) for c in configs for h in homes for i in tasks[h]]
    episodes = [e for e in episodes if not (e.home == cut and e.config == memory.name and e.index == tasks[cut][-1])]
    memories.record(tmp_path, [_task_map(memory, "reordered", full, i) for i in tasks[full]]
                    + [_task_map(memory, "reordered", cut, tasks[cut][0])])
    assert finished_jobs(tmp_path, ds, configs, ["reordered"], homes, episodes) == {("reordered", full)}
    # all episodes but a store short of a map: not finished either
    last = _episode(memory, "reordered", cut, tasks[cut][-1])
    assert finished_jobs(tmp_path, ds, configs, ["reordered"], homes, [*episodes, last]) == {("reordered", full)}
    forget_unfinished(tmp_path, configs, [("reordered", cut)])
    with MemoryStore(memories.store_path(tmp_path, "reordered", memory.name)) as store:
        assert store.homes() == [full] and store.count(full) == len(tasks[full])
    # a memoryless configuration needs no store
    both = {("reordered", full), ("reordered", cut)}
    assert finished_jobs(tmp_path, ds, [base], ["reordered"], homes, episodes) == both


def test_a_plan_resumes_only_the_same_run(tmp_path: Path) -> None:
    ds = generate_dataset(0, train_homes=1, test_homes=2, tasks_per_home=2)
    plan = plan_of(ds, [Config(1.0, False)], ["reordered"], ["home_001"])
    with pytest.raises(ResumeError, match="no run to resume"):
        load_plan(tmp_path, plan)
    save_plan(tmp_path, plan, [{"episodes": 3, "seconds": 12.5}])
    assert load_plan(tmp_path, plan) == [{"episodes": 3, "seconds": 12.5}]
    other = plan_of(ds, [Config(0.5, True)], ["reordered"], ["home_001"])
    with pytest.raises(ResumeError, match="another configs"):
        load_plan(tmp_path, other)
    # a plan from before bench runs stopped reading IQA_* variables: one that took none resumes, one that took
    # some is refused (the options now say what the variables said)
    save_plan(tmp_path, {**plan, "environment": {}}, [{"episodes": 3, "seconds": 12.5}])
    assert load_plan(tmp_path, plan) == [{"episodes": 3, "seconds": 12.5}]
    save_plan(tmp_path, {**plan, "environment": {"IQA_SIM_BRIDGE_CAMERA__RATE_HZ": "2.5"}}, [])
    with pytest.raises(ResumeError, match=r"settings from the environment \(IQA_SIM_BRIDGE_CAMERA__RATE_HZ\), "
                                          "which a bench run no longer reads"):
        load_plan(tmp_path, plan)
    (tmp_path / "plan.json").write_text("{not json")
    with pytest.raises(ResumeError, match="unreadable"):
        load_plan(tmp_path, plan)


def test_the_code_hash_covers_the_bench_s_modules() -> None:
    from iqa.evaluation import resume

    hashed = {p.relative_to(resume._ROOT).as_posix() for g in resume.CODE_GLOBS for p in resume._ROOT.glob(g)}
    modules = ("records", "runner", "report", "suite", "stack_settings", "localstack", "replay", "dataset", "truth")
    assert {f"iqa/evaluation/{m}.py" for m in modules} <= hashed
    assert {"iqa/bench_commands.py", "services/perception/weights/detector.pt"} <= hashed


def test_the_plan_knows_the_contents_of_other_weights(tmp_path: Path) -> None:
    from iqa.evaluation.resume import weights_versions

    weights = tmp_path / "mine.pt"
    weights.write_bytes(b"first")
    configs = [Config(1.0, False, perception="learned", detector=(("weights", str(weights)),)), Config(1.0, False)]
    first = weights_versions(configs)
    assert list(first) == [str(weights)]
    weights.write_bytes(b"second")
    assert weights_versions(configs) != first and weights_versions([Config(1.0, False)]) == {}


@pytest.mark.integration
@pytest.mark.timeout(1200)
def test_a_resumed_bench_runs_only_the_jobs_left_and_gives_the_same_episodes(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    args = ("bench", "--suite", "smoke", "--only", "baseline", "--tasks-per-home", "1", "--splits", "reordered",
            "--workers", "2", "--out", str(out))
    first = iqa(*args, timeout=900)
    assert first.returncode == 0, first.stdout[-2000:] + first.stderr[-2000:]
    episodes = json.loads((out / "episodes.json").read_text())
    assert len(episodes) == 2
    kept, dropped = episodes
    (out / "episodes.json").write_text(json.dumps([kept]))  # as if stopped after one job
    again = iqa(*args, "--resume", timeout=900)
    assert again.returncode == 0, again.stdout[-2000:] + again.stderr[-2000:]
    resumed = json.loads((out / "episodes.json").read_text())
    assert resumed[0] == kept and resumed[1] == dropped  # the home run again answers as it did
    results = json.loads((out / "results.json").read_text())
    assert results["meta"]["episodes"] == 2 and [p["episodes"] for p in results["meta"]["parts"]] == [2, 1]
    other = iqa(*args[:-2], "--out", str(out), "--tasks-per-home", "2", "--resume")
    assert other.returncode != 0 and "another dataset" in other.stdout + other.stderr
