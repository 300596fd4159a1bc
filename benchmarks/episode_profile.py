"""Where a fast-path episode's CPU time goes, by part of the system.

Runs the first N tasks of one test home (a split, one configuration) under cProfile, as `iqa bench` runs them,
and prints the CPU seconds per episode of each part (cumulative time of the functions that do it: a part's
callees count in it; the parts chosen do not call one another), with the sim time, the steps and what the
parts leave. It says how far the default suite is from a CPU budget: the suite's episodes times the
unprofiled cost, over the two cores.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import time
from dataclasses import replace

from common import command_line, machine

from iqa.evaluation.dataset import generate_dataset
from iqa.evaluation.pools import one_thread_each
from iqa.evaluation.records import Config, default_configs
from iqa.evaluation.runner import home_job, select_tasks
from iqa.evaluation.suite import SuiteOptions

# part of the system: (file suffix, function name) of the functions whose cumulative time it is
PARTS: dict[str, tuple[tuple[str, str], ...]] = {
    "physics (DART world step)": (("~", "<built-in method dartpy.simulation.step>"),),
    "controllers and joint commands": (("sim_bridge/core.py", "_run_controllers"),
                                       ("sim_bridge/dart_robot.py", "apply_commands")),
    "laser scans (ray casts)": (("sim_bridge/sensors.py", "simulate_scan"),),
    "camera frames (ray casts, shading)": (("sim_bridge/sensors.py", "render_rgbd"),),
    "ray caster refresh (doors moved)": (("sim_bridge/core.py", "_refresh_caster"),),
    "odometry (kiss-icp, layout fixes)": (("mapping/core.py", "_localise"), ("mapping/odometry.py", "add_scans")),
    "occupancy grid": (("mapping/occupancy.py", "integrate"),),
    "detector": (("perception/oracle.py", "oracle_detections"), ("perception/learned/detector.py", "detect")),
    "semantic map": (("mapping/core.py", "add_frame"),),
    "arm IK (placo)": (("manipulation/ik.py", "solve"),),
    "search order and paths": (("planner/episode.py", "_choose"), ("planner/navigator.py", "plan_path")),
}


def part_seconds(stats: pstats.Stats) -> dict[str, float]:
    """Cumulative seconds of each part's functions."""
    table = stats.stats  # type: ignore[attr-defined]
    out = {}
    for part, funcs in PARTS.items():
        out[part] = sum(ct for (file, _, name), (_, _, _, ct, _) in table.items()
                        if any(file.endswith(suffix) and name == fn for suffix, fn in funcs))
    return out


def profile(split: str, home: str | None, tasks: int, config: Config) -> dict[str, object]:
    """Run the tasks under cProfile; CPU per episode and per part."""
    ds = select_tasks(generate_dataset(), tasks)
    home = home or next(h.name for h in ds.homes if h.split == "test")
    cpu0 = time.process_time()
    searched = home_job(ds, split, home, [config]).approach  # door approach searches outside the profile
    unprofiled = time.process_time() - cpu0
    prof = cProfile.Profile(time.process_time)  # CPU, not wall: the parts add up on a busy machine too
    cpu0, wall0 = time.process_time(), time.perf_counter()
    prof.enable()
    job = home_job(ds, split, home, [config], searched)
    prof.disable()
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    n = len(job.episodes)
    parts = part_seconds(pstats.Stats(prof))
    return {"split": split, "home": home, "config": config.name, "camera": config.sim_settings().camera.model_dump(),
            "episodes": n, "steps": [e.steps for e in job.episodes],
            "sim_seconds_per_episode": round(sum(e.sim_time for e in job.episodes) / n, 1),
            "cpu_seconds_per_episode": round(cpu / n, 2), "wall_seconds_per_episode": round(wall / n, 2),
            "cpu_seconds_per_episode_unprofiled": round(unprofiled / n, 2),
            "parts_seconds_per_episode": {k: round(v / n, 2) for k, v in parts.items()}}


def main() -> None:
    """Parse arguments, profile, print."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", default="reordered")
    parser.add_argument("--home", default=None, help="test home (default: the first)")
    parser.add_argument("--tasks", type=int, default=3, help="the home's first N tasks")
    parser.add_argument("--perception", choices=("oracle", "learned"), default="oracle")
    parser.add_argument("--camera", default=None,
                        help="WxH of the camera (default: the bench's, 160x120 oracle, the robot's 320x240 learned)")
    parser.add_argument("--camera-hz", type=float, default=None,
                        help="camera frames per second (default: the bench's, the sim's 5 oracle, 2.5 learned)")
    parser.add_argument("--suite-episodes", type=int, default=2240,
                        help="episodes of the suite to price (default suite: 5 homes x 32 tasks x 2 splits x 7)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    one_thread_each()  # as a bench worker runs
    baseline = next(c for c in default_configs() if c.decay_lambda == 1.0 and c.agent != "oracle")
    options = SuiteOptions()
    learned = args.perception == "learned"
    camera = args.camera or ("" if learned else options.oracle_camera)
    hz = args.camera_hz if args.camera_hz is not None else (options.learned_camera_hz if learned else None)
    config = replace(baseline, perception=args.perception, camera=camera, camera_hz=hz)
    report = {"command": command_line(), "machine": machine(("dartpy", "kiss-icp", "numpy")),
              **profile(args.split, args.home, args.tasks, config)}
    per, plain = report["cpu_seconds_per_episode"], report["cpu_seconds_per_episode_unprofiled"]
    report["suite_hours_on_two_cores_unprofiled"] = round(args.suite_episodes * plain / 2 / 3600, 2)
    report["budget_seconds_per_episode_for_30_min"] = round(2 * 1800 / args.suite_episodes, 2)
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"command: {report['command']}\nmachine: {report['machine']}")
    print(f"{report['episodes']} episodes of {report['home']} ({report['split']}, {report['config']}), steps "
          f"{report['steps']}, {report['sim_seconds_per_episode']} s of sim time each")
    print(f"CPU {plain} s per episode without the profiler (its first run, door approach searches included), "
          f"{per} s under it (wall {report['wall_seconds_per_episode']} s)")
    print(f"the 30-minute suite allows {report['budget_seconds_per_episode_for_30_min']} s per episode; at "
          f"{plain} s it takes {report['suite_hours_on_two_cores_unprofiled']} h on two cores")
    print("parts, CPU seconds per episode under the profiler (cumulative: a part's callees count in it):")
    parts = report["parts_seconds_per_episode"]
    for part, sec in [*sorted(parts.items(), key=lambda kv: -kv[1]), ("the rest", per - sum(parts.values()))]:
        print(f"  {part:<44} {sec:6.2f} s  ({100 * sec / per:4.1f}%)")


if __name__ == "__main__":
    main()
