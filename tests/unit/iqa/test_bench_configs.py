"""Choosing which benchmark configurations run (`iqa bench --only`, `--lambdas`, `--policy`, `--semantic`);
failed jobs."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from iqa.bench_commands import bench
from iqa.cli import app
from iqa.evaluation import report, runner
from iqa.evaluation.dataset import generate_dataset
from iqa.evaluation.jobs import HomeJob
from iqa.evaluation.pools import LocalPool
from iqa.evaluation.records import (
    Config,
    Episode,
    default_configs,
    learned_configs,
    parse_camera,
    parse_detector,
    parse_policy,
    parse_semantic,
    select_configs,
)
from iqa.evaluation.resume import plan_of
from iqa.evaluation.suite import SuiteError, SuiteOptions, suite_configs
from services.mapping.settings import SemanticSettings
from support.stack import iqa


def test_select_configs_by_kind() -> None:
    configs = default_configs() + learned_configs()
    assert [c.name for c in select_configs(configs, ["oracle"])] == ["oracle floor"]
    learned = select_configs(configs, ["learned"])
    assert learned and all(c.perception == "learned" for c in learned)
    baseline = select_configs(configs, ["baseline"])
    assert {c.decay_lambda for c in baseline} == {1.0} and all(c.agent != "oracle" for c in baseline)
    memory = select_configs(configs, ["memory"])
    assert memory and all(c.decay_lambda < 1.0 for c in memory)
    early = select_configs(configs, ["early-stop"])
    assert early and all(c.early_stop and c.decay_lambda < 1.0 for c in early)
    assert len(early) == sum(c.early_stop for c in memory)
    assert len(select_configs(configs, ["baseline", "memory", "oracle"])) == len(configs)
    with pytest.raises(ValueError, match="unknown configuration kinds"):
        select_configs(configs, ["everything"])


def test_bench_rejects_an_unknown_kind() -> None:
    run = iqa("bench", "--suite", "smoke", "--only", "baseline,nonsense", timeout=300)
    assert run.returncode != 0
    assert "unknown configuration kinds ['nonsense']" in run.stdout + run.stderr


@pytest.mark.parametrize("lambdas, message", [("0,2", "0 < λ ≤ 1"), ("half", "numbers separated by commas")])
def test_bench_rejects_bad_lambdas(lambdas: str, message: str) -> None:
    run = iqa("bench", "--lambdas", lambdas, "--out", "/nonexistent/never-written", timeout=300)
    assert run.returncode != 0
    assert message in run.stdout + run.stderr


def test_the_default_suite_over_chosen_lambdas() -> None:
    names = [c.name for c in default_configs((1.0, 0.5))]
    assert names == ["λ=1 ES=off thesis", "λ=0.5 ES=off thesis", "λ=0.5 ES=on thesis", "oracle floor"]


def test_policy_changes_reach_the_planner_settings_and_the_names() -> None:
    changes = parse_policy("early_stop_counting=true, theta=0.9")
    cfg = replace(Config(0.25, True), policy=changes)
    settings = cfg.planner_settings()
    assert settings.early_stop_counting is True and settings.theta == 0.9
    assert settings.use_memory and settings.decay_lambda == 0.25 and settings.early_stop
    assert cfg.name == "λ=0.25 ES=on thesis early_stop_counting=true theta=0.9"
    assert not Config(1.0, False).planner_settings().use_memory


@pytest.mark.parametrize("text, message", [
    ("early_stop_counting", "name=value"),
    ("decay_lambda=0.5", "set by each configuration"),
    ("thetta=0.9", "unknown planner policy setting 'thetta'"),
    ("theta=2", "bad planner policy: theta"),
])
def test_bad_policy_changes_are_refused(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        parse_policy(text)


def test_bench_rejects_a_bad_policy() -> None:
    run = iqa("bench", "--policy", "k=-1", "--out", "/nonexistent/never-written", timeout=300)
    assert run.returncode != 0
    assert "bad planner policy: k" in run.stdout + run.stderr


def test_semantic_map_changes_reach_the_map_settings_and_the_names() -> None:
    cfg = replace(Config(0.25, True, perception="learned"), semantic=parse_semantic("min_detection_rate=0.6"))
    assert cfg.semantic_settings().core().min_detection_rate == 0.6
    assert cfg.name == "λ=0.25 ES=on thesis learned min_detection_rate=0.6"
    assert Config(1.0, False).semantic_settings().min_detection_rate == 0.5
    with pytest.raises(ValueError, match="unknown semantic map setting 'min_rate'"):
        parse_semantic("min_rate=0.6")
    with pytest.raises(ValueError, match="bad semantic map: min_detection_rate"):
        parse_semantic("min_detection_rate=1.5")


def test_every_semantic_setting_reaches_the_maps_core() -> None:
    # a setting the bench accepts but the map's core never sees would change a configuration's name, not its map
    changed = {"alpha": 0.4, "min_points_seen": 4, "min_score": 0.2, "object_merge_radius": 0.1,
               "exclusive_radius": 0.05, "min_observations": 3, "min_detection_rate": 0.6, "min_track_score": 0.4}
    assert set(changed) == set(SemanticSettings.model_fields)
    core = SemanticSettings(**changed).core()
    assert {k: getattr(core, k) for k in changed} == changed
    assert parse_semantic("min_score=0.25") == (("min_score", "0.25"),)


def test_a_configuration_names_its_camera() -> None:
    robot = Config(1.0, False).sim_settings()
    assert (robot.camera.width, robot.camera.height) == (320, 240)
    coarse = replace(Config(1.0, False), camera="160x120").sim_settings().camera
    assert (coarse.width, coarse.height, coarse.rate_hz) == (160, 120, robot.camera.rate_hz)
    slow = replace(Config(1.0, False), camera_hz=2.5).sim_settings().camera
    assert (slow.width, slow.height, slow.rate_hz) == (320, 240, 2.5)
    assert parse_camera("640X480") == (640, 480)
    for bad in ("160", "ax120", "4x4"):
        with pytest.raises(ValueError, match="WIDTHxHEIGHT"):
            parse_camera(bad)


def test_each_perception_gets_its_camera() -> None:
    # iqa bench: the oracle's configurations see through a 160x120 camera, the learned detector's through the
    # robot's at the learned camera rate (0: the sim bridge's)
    configs = suite_configs(SuiteOptions(perception="both"))
    cameras = {(c.perception, c.camera, c.camera_hz) for c in configs}
    assert cameras == {("oracle", "160x120", None), ("learned", "", 2.5)}
    robot = SuiteOptions(suite="smoke", perception="learned", oracle_camera="robot", learned_camera_hz=0.0)
    assert {c.camera_hz for c in suite_configs(robot)} == {None}
    small = suite_configs(SuiteOptions(perception="both", learned_camera="160x120"))
    assert {(c.perception, c.camera) for c in small} == {("oracle", "160x120"), ("learned", "160x120")}
    with pytest.raises(SuiteError, match="--learned-camera: a camera is WIDTHxHEIGHT"):
        suite_configs(SuiteOptions(perception="learned", learned_camera="4x4"))


def test_bench_rejects_a_bad_oracle_camera() -> None:
    run = iqa("bench", "--oracle-camera", "huge", "--out", "/nonexistent/never-written", timeout=300)
    assert run.returncode != 0
    assert "--oracle-camera: a camera is WIDTHxHEIGHT" in run.stdout + run.stderr


def test_bench_rejects_an_unknown_home() -> None:
    run = iqa("bench", "--suite", "smoke", "--homes", "home_000,nowhere", "--out", "/nonexistent/never-written",
              timeout=300)
    assert run.returncode != 0
    assert "--homes: not a test home: home_000, nowhere; there are " in run.stdout + run.stderr


def _job_that_fails_in_one_home(ds, split, home, configs, approach, on_episode=None, task=None):
    """A stand-in for a home's job: the second test home raises, the others answer their task."""
    if home == "home_002":
        raise RuntimeError("the simulation of this home blew up")
    episode = Episode("λ=1 ES=off thesis", split, home, task, "existence", "yes", "yes", 5, 1.0, 10.0, False)
    on_episode(episode)
    return HomeJob([episode], {})


def test_a_job_that_fails_loses_only_its_home(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:
    monkeypatch.setattr(runner, "home_job", _job_that_fails_in_one_home)
    kept: list[int] = []

    def keep(eps: list[Episode]) -> None:
        kept.append(len(eps))
        report.write_episodes(tmp_path / "e.json", eps)

    heard: list[int] = []
    ds = generate_dataset(0, train_homes=1, test_homes=3, tasks_per_home=1)
    homes = [h.name for h in ds.homes if h.split == "test"]
    pool = LocalPool(2)
    try:
        run = runner.run_bench(ds, [Config(1.0, False)], ["static"], homes, pool, on_episodes=keep,
                               on_progress=heard.append)
    finally:
        pool.close()
    assert homes[1] == "home_002" and [e.home for e in run.episodes] == [homes[0], homes[2]]
    assert len(run.failed_jobs) == 1
    assert run.failed_jobs[0].startswith("static home_002 task 0 λ=1 ES=off thesis: RuntimeError: the simulation")
    assert heard == sorted(heard) and heard[-1] == 2  # the episodes as they end, never going back
    assert kept == [1, 2]  # on disk after each finished job
    assert len(json.loads((tmp_path / "e.json").read_text())) == 2
    assert [s.episodes for s in run.summaries] == [2]


def test_bench_rejects_an_unknown_split() -> None:
    run = iqa("bench", "--suite", "smoke", "--splits", "reordered,train", "--out", "/nonexistent/never-written",
              timeout=300)
    assert run.returncode != 0
    assert "--splits must name reordered and/or static, got 'reordered,train'" in run.stdout + run.stderr


def test_detector_changes_reach_the_detector_the_perception_names_and_the_names() -> None:
    changes = parse_detector("score_threshold=0.4, min_pixels=6")
    configs = suite_configs(SuiteOptions(perception="both", detector="score_threshold=0.4, min_pixels=6"))
    learned = [c for c in configs if c.perception == "learned"]
    oracle = [c for c in configs if c.perception == "oracle" and c.agent != "oracle"]
    assert learned and all(c.detector == changes for c in learned)
    assert oracle and all(c.detector == (("min_pixels", "6"),) for c in oracle)  # the oracle reads only min_pixels
    assert next(c for c in configs if c.agent == "oracle").detector == ()
    assert learned[0].name == "λ=1 ES=off thesis learned score_threshold=0.4 min_pixels=6"
    settings = learned[0].detector_settings()
    assert (settings.detector, settings.score_threshold, settings.min_pixels) == ("learned", 0.4, 6)
    assert oracle[0].detector_settings().detector == "oracle"
    with pytest.raises(SuiteError, match="--detector score_threshold: no configuration's detector reads it"):
        suite_configs(SuiteOptions(detector="score_threshold=0.4"))


@pytest.mark.parametrize("text, message", [
    ("detector=oracle", r"detector is set by each configuration \(--perception\), not by --detector"),
    ("score=0.4", "unknown detector setting 'score'; known: bf16, max_oversize, min_pixels, score_threshold, "
                  "threads, weights"),
    ("score_threshold=2", "bad detector: score_threshold"),
    ("weights=/nonexistent/detector.pt", "bad detector: weights: no file /nonexistent/detector.pt"),
])
def test_bad_detector_changes_are_refused(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        parse_detector(text)


def test_bench_rejects_a_bad_detector_change() -> None:
    run = iqa("bench", "--detector", "threads=0", "--out", "/nonexistent/never-written", timeout=300)
    assert run.returncode != 0
    assert "bad detector: threads" in run.stdout + run.stderr


def test_a_run_reads_no_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    # what the environment changed before (the camera's rate, the detector's threshold, the maps) is an option now
    monkeypatch.setenv("IQA_SIM_BRIDGE_CAMERA__RATE_HZ", "1.0")
    monkeypatch.setenv("IQA_PERCEPTION_SCORE_THRESHOLD", "0.9")
    monkeypatch.setenv("IQA_MAPPING_GRID__MARGIN", "2.0")
    cfg = Config(0.5, True, perception="learned")
    assert cfg.sim_settings().camera.rate_hz == 5.0
    assert cfg.detector_settings().score_threshold == 0.35
    mapping = cfg.mapping_settings()
    assert mapping.grid.margin == 0.5 and (mapping.memory.decay_lambda, mapping.memory.mode) == (0.5, "thesis")

    plan = plan_of(generate_dataset(0, train_homes=1, test_homes=1, tasks_per_home=1), [cfg], ["static"], ["h"])
    assert "environment" not in plan


def test_the_options_default_as_the_command_does_and_write_back_the_command() -> None:
    import inspect
    import shlex
    from dataclasses import asdict, fields

    import typer

    params = inspect.signature(bench).parameters
    assert {f.name: f.default for f in fields(SuiteOptions)} == \
        {name: p.default for name, p in params.items() if name != "publish"}
    options = SuiteOptions(suite="smoke", homes="home_001", splits="static", only="baseline,oracle",
                           policy="theta=0.9, k=2", detector="min_pixels=6", learned_camera_hz=0.0, resume=True)
    line = options.command_line()
    assert line.startswith("iqa bench --suite smoke --out runs/bench --seed 0 --homes home_001 --splits static ")
    assert "--policy 'theta=0.9, k=2'" in line and "--resume" not in line and "--dataset" not in line
    command = typer.main.get_command(app).commands["bench"]
    parsed = command.make_context("bench", shlex.split(line)[2:]).params
    assert {**parsed, "resume": True} == {**asdict(options), "publish": None}


def test_bench_refuses_a_bad_results_name_before_running() -> None:
    run = iqa("bench", "--suite", "smoke", "--publish", "../elsewhere", "--out", "/nonexistent/never-written",
              timeout=300)
    assert run.returncode != 0
    assert "--publish: a results name is letters, digits" in run.stdout + run.stderr


def test_place_evidence_forgets_at_its_own_decay_not_the_memorys(scene) -> None:
    cfg = Config(0.25, True, policy=parse_policy("early_stop_rule=evidence,place_decay=0.1"))
    evidence = runner.home_evidence(scene, cfg)
    assert evidence.lam == pytest.approx(0.1) and evidence.n == 0
    assert evidence.receptacles == tuple(r.name for r in scene.receptacles)
    assert runner.home_evidence(scene, Config(0.25, True)).lam == pytest.approx(0.05)
    evidence.add([evidence.receptacles[0]], {evidence.receptacles[0]: [1]})
    evidence.add([evidence.receptacles[0]], {})
    assert evidence.looked[0] == pytest.approx(0.9 + 1.0) and evidence.found[0, 1] == pytest.approx(0.9)


def test_the_habits_ceiling_runs_only_when_asked_for_with_the_policy_and_no_memory() -> None:
    assert not any(c.agent == "habits" for c in suite_configs(SuiteOptions()))
    configs = suite_configs(SuiteOptions(only="baseline,habits", policy="stop_risk=0.02"))
    ceiling = next(c for c in configs if c.agent == "habits")
    assert [c.name for c in configs] == ["λ=1 ES=off thesis stop_risk=0.02", "oracle habits stop_risk=0.02"]
    settings = ceiling.planner_settings()
    assert settings.early_stop and not settings.use_memory and settings.stop_risk == 0.02


def test_habit_presence_is_the_chance_of_at_least_one_instance(scene) -> None:
    from iqa.evaluation.truth import habit_presence
    from world.vocabulary import class_id

    names = [r.name for r in scene.receptacles]
    p = habit_presence(scene, {"spoon": {names[0]: 3.0, names[1]: 1.0}})
    spoon = class_id("spoon")
    # 0-3 instances uniformly, each at names[0] with 3/4: 1 - (1/4)^n averaged over n = 0..3
    assert p[0, spoon] == pytest.approx((0 + 0.75 + (1 - 1 / 16) + (1 - 1 / 64)) / 4)
    assert p[1, spoon] == pytest.approx((0 + 0.25 + (1 - 0.5625) + (1 - 0.421875)) / 4)
    assert p[2:, spoon].sum() == 0.0 and p[:, class_id("fork")].sum() == 0.0
