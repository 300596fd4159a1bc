"""Cost of the simulated sensors over a kitchen-like scene of about 60 solids.

Prints milliseconds per laser scan (1440 rays) and per camera frame (default resolution and 320x240),
median of N runs, with the machine and the command line. `--json` prints one JSON object instead.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import statistics
import sys
import time
from collections.abc import Callable
from importlib import metadata
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from services.sim_bridge.geometry import Solid, pose_xyz_yaw  # noqa: E402
from services.sim_bridge.raycast import BatchRaycaster  # noqa: E402
from services.sim_bridge.sensors import CameraSpec, LaserSpec, render_rgbd, simulate_scan  # noqa: E402

ROOM = (5.0, 4.0, 2.6)


def _box(
    name: str,
    size: tuple[float, float, float],
    xyz: tuple[float, float, float],
    yaw: float = 0.0,
    color: tuple[float, float, float] = (0.7, 0.7, 0.7),
    label: int = 0,
) -> Solid:
    """A box solid centred at xyz."""
    return Solid(name, "box", size, pose_xyz_yaw(*xyz, yaw), color, label)


def structure() -> list[Solid]:
    """Floor, ceiling and four walls of the room (6 solids)."""
    lx, ly, lz = ROOM
    t = 0.1
    grey = (0.8, 0.8, 0.78)
    return [
        _box("floor", (lx, ly, t), (lx / 2, ly / 2, -t / 2), color=(0.55, 0.45, 0.35)),
        _box("ceiling", (lx, ly, t), (lx / 2, ly / 2, lz + t / 2), color=grey),
        _box("wall_s", (lx, t, lz), (lx / 2, -t / 2, lz / 2), color=grey),
        _box("wall_n", (lx, t, lz), (lx / 2, ly + t / 2, lz / 2), color=grey),
        _box("wall_w", (t, ly, lz), (-t / 2, ly / 2, lz / 2), color=grey),
        _box("wall_e", (t, ly, lz), (lx + t / 2, ly / 2, lz / 2), color=grey),
    ]


def furniture() -> list[Solid]:
    """Counters, cabinets, fridge, microwave, table, sink, burners and shelves (27 solids)."""
    wood, white, steel = (0.6, 0.45, 0.3), (0.92, 0.92, 0.9), (0.6, 0.62, 0.65)
    solids = [_box(f"counter{i}", (0.8, 0.6, 0.9), (0.4 + 0.8 * i, 3.7, 0.45), color=wood) for i in range(5)]
    solids += [_box(f"upper{i}", (0.8, 0.35, 0.7), (0.4 + 0.8 * i, 3.82, 1.85), color=wood) for i in range(4)]
    solids += [
        _box("fridge", (0.7, 0.7, 1.8), (4.6, 3.6, 0.9), color=white),
        _box("fridge_door", (0.7, 0.05, 1.8), (4.6, 3.22, 0.9), color=white),
        _box("microwave", (0.5, 0.4, 0.3), (2.0, 3.75, 1.05), color=steel),
        _box("microwave_door", (0.5, 0.03, 0.3), (2.0, 3.535, 1.05), color=(0.2, 0.2, 0.2)),
        _box("table_top", (1.2, 0.8, 0.04), (2.5, 1.5, 0.74), color=wood),
        _box("sink", (0.5, 0.4, 0.05), (1.2, 3.7, 0.92), color=steel),
    ]
    solids += [
        _box(f"leg{i}", (0.05, 0.05, 0.72), (2.5 + sx * 0.55, 1.5 + sy * 0.35, 0.36), color=wood)
        for i, (sx, sy) in enumerate([(-1, -1), (-1, 1), (1, -1), (1, 1)])
    ]
    solids += [
        Solid(
            f"burner{i}",
            "cylinder",
            (0.09, 0.09, 0.02),
            pose_xyz_yaw(2.9 + 0.25 * (i % 2), 3.6 + 0.2 * (i // 2), 0.91),
            (0.1, 0.1, 0.1),
        )
        for i in range(4)
    ]
    solids += [_box(f"shelf{i}", (0.3, 1.0, 0.03), (0.15, 1.5, 0.5 + 0.45 * i), color=wood) for i in range(3)]
    solids += [_box("bin", (0.35, 0.35, 0.5), (4.7, 0.3, 0.25), color=(0.2, 0.4, 0.2))]
    return solids


def objects(rng: np.random.Generator) -> list[Solid]:
    """Small objects on the table, the counters and the shelves (28 solids)."""

    def spot() -> tuple[float, float, float]:
        if rng.random() < 0.5:
            return float(rng.uniform(2.0, 3.0)), float(rng.uniform(1.2, 1.8)), 0.76
        return float(rng.uniform(0.2, 3.8)), float(rng.uniform(3.5, 3.9)), 0.9

    solids = []
    for i in range(12):
        r = float(rng.uniform(0.03, 0.05))
        x, y, z = spot()
        solids.append(
            Solid(f"fruit{i}", "sphere", (r, r, r), pose_xyz_yaw(x, y, z + r), tuple(rng.random(3)), 256 + i)
        )
    for i in range(8):
        r, h = float(rng.uniform(0.04, 0.08)), float(rng.uniform(0.05, 0.12))
        x, y, z = spot()
        solids.append(
            Solid(
                f"mug{i}", "cylinder", (r, r, h), pose_xyz_yaw(x, y, z + h / 2), tuple(rng.random(3)), 512 + i
            )
        )
    for i in range(8):
        size = (float(rng.uniform(0.08, 0.25)), float(rng.uniform(0.08, 0.2)), float(rng.uniform(0.03, 0.12)))
        x, y, z = spot()
        solids.append(
            _box(
                f"item{i}",
                size,
                (x, y, z + size[2] / 2),
                float(rng.uniform(0, np.pi)),
                tuple(rng.random(3)),
                768 + i,
            )
        )
    return solids


def kitchen(seed: int = 0) -> list[Solid]:
    """A kitchen-like scene of 61 solids."""
    return structure() + furniture() + objects(np.random.default_rng(seed))


def median_ms(fn: Callable[[], object], runs: int, warmup: int = 3) -> float:
    """Median wall time of fn in milliseconds over `runs` calls after `warmup` calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def camera_pose() -> np.ndarray:
    """Optical frame at 1.2 m in the room, looking towards the counters and slightly down."""
    pitch = np.radians(20.0)
    forward = np.array([0.0, np.cos(pitch), -np.sin(pitch)])
    right = np.array([1.0, 0.0, 0.0])
    down = np.cross(forward, right)
    T = np.eye(4)
    T[:3, :3] = np.stack([right, down, forward], axis=1)
    T[:3, 3] = (2.5, 0.6, 1.2)
    return T


def cpu_model() -> str:
    """CPU model name from /proc/cpuinfo (or the platform's processor string)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine() -> dict[str, object]:
    """Machine, interpreter and package versions."""
    return {
        "nproc": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "cpu_model": cpu_model(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "trimesh": metadata.version("trimesh"),
        "embreex": metadata.version("embreex"),
    }


def measure(runs: int) -> dict[str, object]:
    """Time building, updating and the sensors over the kitchen scene."""
    solids = kitchen()
    caster = BatchRaycaster(solids)
    laser = LaserSpec()
    T_laser = pose_xyz_yaw(2.5, 2.0, 0.25, 0.3)
    rng = np.random.default_rng(0)
    T_cam = camera_pose()
    door = next(i for i, s in enumerate(solids) if s.name == "fridge_door")
    poses = [solids[door].pose, solids[door].pose @ pose_xyz_yaw(0, 0, 0, 0.5)]
    counter = iter(range(10**9))

    def moved() -> None:
        scene = list(solids)
        scene[door] = solids[door].moved(poses[next(counter) % 2])
        caster.update(scene)

    results: dict[str, float] = {
        "build_ms": median_ms(lambda: BatchRaycaster(solids), runs),
        "update_unchanged_ms": median_ms(lambda: caster.update(solids), runs),
        "update_door_moved_ms": median_ms(moved, runs),
    }
    caster.update(solids)
    results["laser_scan_1440_ms"] = median_ms(lambda: simulate_scan(caster, T_laser, laser, rng), runs)
    for spec in (CameraSpec(), CameraSpec(width=320, height=240)):
        key = f"camera_{spec.width}x{spec.height}_ms"
        results[key] = median_ms(lambda spec=spec: render_rgbd(caster, solids, T_cam, spec), runs)
    return {
        "scene": {"solids": len(solids), "triangles": caster.num_triangles, "backend": caster.backend},
        "runs": runs,
        "results_ms": {k: round(v, 3) for k, v in results.items()},
    }


def main(argv: list[str] | None = None) -> None:
    """Parse arguments, measure, print."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=50, help="timed runs per measurement (median)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    report = {"command": shlex.join([sys.executable, *sys.argv]), "machine": machine(), **measure(args.runs)}
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"command: {report['command']}")
    m = report["machine"]
    print(
        f"machine: {m['nproc']} cpu(s), {m['cpu_model']}; python {m['python']}, numpy {m['numpy']}, "
        f"trimesh {m['trimesh']}, embreex {m['embreex']}"
    )
    s = report["scene"]
    print(
        f"scene: {s['solids']} solids, {s['triangles']} triangles, backend {s['backend']}; "
        f"median of {report['runs']} runs"
    )
    for key, value in report["results_ms"].items():
        print(f"  {key:<24} {value:8.3f} ms")


if __name__ == "__main__":
    main()
