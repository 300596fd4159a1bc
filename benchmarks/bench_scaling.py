"""Episodes per second of `iqa bench` on this machine's worker processes (1 and 2) and on real Ray clusters of
one and two one-CPU nodes (a head and a worker in network namespaces, `iqa.raycluster`), the same slice of the
suite each way; the episodes must be the same every way. Efficiency per added CPU, and the default suite's wall
time projected onto N CPUs from the measured cost of an episode.

Needs root (network namespaces) and Ray (`pip install -e '.[cluster]'`); run it on an idle machine.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

from common import command_line, machine

from iqa import netns
from iqa.raycluster import ray_cluster

ROOT = Path(__file__).resolve().parents[1]
IQA = [sys.executable, "-m", "iqa.cli", "bench"]
SLICE = ["--suite", "default", "--tasks-per-home", "1", "--only", "baseline"]  # 10 one-episode jobs
WAYS = ("local1", "local2", "ray1", "ray2")
SUITE_JOBS, SUITE_TASKS = 70, 32  # the default suite: 5 homes x 2 splits x 7 configurations, 32 tasks a job


def _bench(argv: list[str], out: Path, env: dict[str, str]) -> dict:
    """One run of the slice: its wall seconds from start to exit, and its results' meta."""
    t0 = time.perf_counter()
    run = subprocess.run([*argv, "--out", str(out)], capture_output=True, text=True, cwd=ROOT, env=env, check=False)
    wall = time.perf_counter() - t0
    if run.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed:\n{run.stdout[-2000:]}{run.stderr[-2000:]}")
    meta = json.loads((out / "results.json").read_text())["meta"]
    return {"wall_seconds": round(wall, 1), "run_seconds": meta["seconds"], "episodes": meta["episodes"],
            "episodes_per_second": round(meta["episodes"] / wall, 4), "placement": meta.get("placement")}


def run_way(way: str, slice_args: list[str], folder: Path) -> dict:
    """The slice one way: local1/local2 (worker processes) or ray1/ray2 (a cluster of one or two nodes)."""
    out = folder / way
    if way.startswith("local"):
        return _bench([*IQA, *slice_args, "--workers", way[-1]], out, {**os.environ})
    nodes = int(way[-1])
    with netns.two_hosts(f"sc{os.getpid() % 1000}{nodes}") as hosts, \
            ray_cluster(hosts, folder / f"{way}-cluster", worker=nodes == 2) as cluster:
        argv = hosts.cmd(hosts.a, [*IQA, *slice_args, "--ray", cluster.address])
        return _bench(argv, out, cluster.env)


def projection(seconds_per_episode: float, efficiency: float, cpus: int) -> dict:
    """The default suite's wall time on `cpus` CPUs at the measured cost of an episode: by CPU alone (the work
    spread perfectly at the measured efficiency) and in whole jobs (a memory sequence of 32 tasks runs in order
    on one CPU, so the suite takes at least ceil(70 / cpus) job lengths)."""
    job = SUITE_TASKS * seconds_per_episode
    spread = SUITE_JOBS * job / (cpus * max(efficiency, 1e-9))
    rounds = math.ceil(SUITE_JOBS / cpus) * job / max(efficiency, 1e-9)
    needed = 1800.0 * cpus * efficiency / (SUITE_JOBS * SUITE_TASKS)
    return {"cpus": cpus, "minutes_spread": round(spread / 60, 1), "minutes_in_whole_jobs": round(rounds / 60, 1),
            "seconds_per_episode_for_30_minutes_spread": round(needed, 2)}


def main() -> None:
    """Run the ways, check they agree, print the report."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ways", default=",".join(WAYS), help=f"comma-separated, of {', '.join(WAYS)}")
    parser.add_argument("--slice", default=" ".join(SLICE), help="the `iqa bench` options of the slice")
    parser.add_argument("--out", type=Path, default=Path("runs/bench-scaling"))
    parser.add_argument("--cpus", type=int, default=16, help="CPUs to project the default suite onto")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    if not netns.available():
        sys.exit("error: needs root and iproute2 for the network namespaces of the Ray nodes")
    slice_args = args.slice.split()
    ways = [w.strip() for w in args.ways.split(",") if w.strip()]
    results = {way: run_way(way, slice_args, args.out) for way in ways}
    files = {way: (args.out / way / "episodes.json").read_bytes() for way in ways}
    report: dict = {"command": command_line(), "machine": machine(("ray", "dartpy", "numpy")),
                    "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()), "slice": slice_args,
                    "ways": results, "same_episodes": len(set(files.values())) == 1}
    for kind in ("local", "ray"):
        one, two = results.get(f"{kind}1"), results.get(f"{kind}2")
        if one and two:
            report[f"{kind}_efficiency"] = round(two["episodes_per_second"] / (2 * one["episodes_per_second"]), 3)
    base = results.get("local1") or next(iter(results.values()))
    per_episode = base["wall_seconds"] / base["episodes"]
    efficiency = report.get("ray_efficiency", report.get("local_efficiency", 1.0))
    report["seconds_per_episode"] = round(per_episode, 2)
    report["projection"] = projection(per_episode, efficiency, args.cpus)
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"command: {report['command']}\nmachine: {report['machine']}\nslice: {' '.join(slice_args)}")
    for way, r in results.items():
        print(f"  {way:<7} {r['episodes']} episodes in {r['wall_seconds']:7.1f} s: {r['episodes_per_second']:.4f} "
              f"per second" + (f"  placement {sorted(set(r['placement'].values()))}" if r["placement"] else ""))
    print(f"same episodes every way: {report['same_episodes']}")
    for kind in ("local", "ray"):
        if f"{kind}_efficiency" in report:
            print(f"{kind} efficiency of the second CPU: {report[f'{kind}_efficiency']}")
    p = report["projection"]
    print(f"default suite on {p['cpus']} CPUs at {per_episode:.1f} s per episode: {p['minutes_spread']} min spread, "
          f"{p['minutes_in_whole_jobs']} min in whole jobs; 30 minutes needs "
          f"{p['seconds_per_episode_for_30_minutes_spread']} s per episode")


if __name__ == "__main__":
    main()
