"""Resuming a stopped `iqa bench` run: finished jobs kept, stopped ones run again from their first task, and
runs of another plan refused; the same jobs on a two-node Ray cluster give the same episodes, and a node that dies
loses only its job, which --resume finishes."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from iqa import netns
from iqa.evaluation import memories
from iqa.evaluation.dataset import generate_dataset
from iqa.evaluation.memories import TaskMap
from iqa.evaluation.records import Config, Episode
from iqa.evaluation.resume import ResumeError, finished_jobs, forget_unfinished, load_plan, plan_of, save_plan
from iqa.raycluster import ray_cluster
from services.mapping.store import MemoryStore
from support.stack import IQA, ROOT, iqa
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
    singles = {("reordered", h, base.name, i) for h in homes for i in tasks[h]}  # memoryless: task by task
    done = singles | {("reordered", full, memory.name, None)}
    assert finished_jobs(tmp_path, ds, configs, ["reordered"], homes, episodes) == done
    # all episodes but a store short of a map: not finished either
    last = _episode(memory, "reordered", cut, tasks[cut][-1])
    assert finished_jobs(tmp_path, ds, configs, ["reordered"], homes, [*episodes, last]) == done
    forget_unfinished(tmp_path, [("reordered", cut, memory.name, None)])
    with MemoryStore(memories.store_path(tmp_path, "reordered", memory.name)) as store:
        assert store.homes() == [full] and store.count(full) == len(tasks[full])
    # a memoryless configuration needs no store
    assert finished_jobs(tmp_path, ds, [base], ["reordered"], homes, episodes) == singles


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
    modules = ("records", "runner", "report", "suite", "stack_settings", "localstack", "replay", "dataset", "truth",
               "jobs", "pools", "cluster")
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


# the oracle floor's tasks (one or two per smoke home): whole simulated episodes, each a job of its own, cheap
SLICE = ("bench", "--suite", "smoke", "--only", "oracle", "--tasks-per-home", "1", "--splits", "reordered")
FLOOR = ("bench", "--suite", "smoke", "--only", "oracle", "--tasks-per-home", "2", "--splits", "reordered")


@pytest.mark.integration
@pytest.mark.timeout(1200)
def test_a_resumed_bench_runs_only_the_jobs_left_and_gives_the_same_episodes(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    args = (*SLICE, "--workers", "2", "--out", str(out))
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


def _rows(out: Path) -> list[dict]:
    """results.json's rows without the wall time, which no two runs share."""
    rows = json.loads((out / "results.json").read_text())["configurations"]
    return [{k: v for k, v in row.items() if k != "seconds"} for row in rows]


@pytest.mark.integration
@pytest.mark.timeout(1500)
@pytest.mark.skipif(not netns.available(), reason="needs root and iproute2 for network namespaces")
def test_a_two_node_ray_cluster_gives_the_local_episodes_and_a_killed_node_loses_only_its_job(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    local_run = tmp_path / "local"
    here = iqa(*FLOOR, "--workers", "2", "--out", str(local_run), timeout=900)
    assert here.returncode == 0, here.stdout[-2000:] + here.stderr[-2000:]
    with netns.two_hosts(f"rc{os.getpid() % 10000}") as hosts, ray_cluster(hosts, tmp_path / "ray") as cluster:
        def bench(out: Path, *more: str, env: dict[str, str] = cluster.env) -> subprocess.Popen:
            return subprocess.Popen(hosts.cmd(hosts.a, [*IQA, *FLOOR, "--out", str(out), "--ray", cluster.address,
                                                        *more]), cwd=ROOT, env=env, text=True,
                                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT)

        # the cluster takes no driver without its token
        strangers = {k: v for k, v in cluster.env.items() if not k.startswith("RAY_AUTH")} | {"HOME": str(tmp_path)}
        text = bench(tmp_path / "refused", env=strangers).communicate(timeout=300)[0]
        assert "no token to join it: pass --ray-token FILE" in text, text[-3000:]
        wrong = tmp_path / "wrong-token"
        wrong.write_text("0" * 64)
        wrong.chmod(0o600)
        text = bench(tmp_path / "refused", "--ray-token", str(wrong), env=strangers).communicate(timeout=300)[0]
        assert "cannot join the cluster" in text and "is the token the cluster's?" in text, text[-3000:]
        assert not (tmp_path / "refused" / "episodes.json").exists()

        out = tmp_path / "spread"
        run = bench(out)
        text = run.communicate(timeout=900)[0]
        assert run.returncode == 0, text[-3000:]
        assert (out / "episodes.json").read_bytes() == (local_run / "episodes.json").read_bytes()
        assert _rows(out) == _rows(local_run)
        placement = json.loads((out / "results.json").read_text())["meta"]["placement"]
        assert len(placement) == 4 and set(placement.values()) == {hosts.addr_a, hosts.addr_b}  # both nodes
        # the worker node dies under its job: that job alone is lost and listed, and --resume finishes it
        out = tmp_path / "killed"
        run = bench(out)
        cluster.wait_task(cluster.workers[0], "ray_job")
        cluster.kill(cluster.workers[0])
        text = run.communicate(timeout=900)[0]
        assert run.returncode != 0 and "1 of 4 jobs failed" in text, text[-3000:]
        assert "its Ray worker or node was lost" in text, text[-3000:]
        survived = json.loads((out / "episodes.json").read_text())
        assert len(survived) == 3
        again = bench(out, "--resume")
        text = again.communicate(timeout=900)[0]
        assert again.returncode == 0, text[-3000:]
        assert (out / "episodes.json").read_bytes() == (local_run / "episodes.json").read_bytes()
        meta = json.loads((out / "results.json").read_text())["meta"]
        assert list(meta["placement"].values()) == [hosts.addr_a] and meta["failed_jobs"] == []  # the lost job, here
