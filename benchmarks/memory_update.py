"""Cost of the memorial map: update per task at n = 10, 100, 1000 finished tasks, store writes, recompute.

For each grid (the default kitchen at 0.25 m and at 0.05 m, C = len(CLASS_NAMES)) and each n, prints the
median time of one MemorialMap.add (uniform and observed decay; should not grow with n), of one
MemoryStore.add_task (no tracked λ, and two tracked λ updated in the same transaction), of getting M*
for a tracked λ and of recomputing it for another λ from the n stored tasks, and the size of a stored
task record. Task maps are synthetic: object patches of every class plus sparse false positives. And the place
evidence's (`services/mapping/places.py`): one task folded in, and the presence of every place, at each n.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
from common import command_line, machine, median_ms

from services.mapping.memory import MemorialMap
from services.mapping.places import PLACE_DECAY, PlaceEvidence
from services.mapping.store import MemoryStore, encode_coverage, encode_probs
from world.grid import GridSpec
from world.vocabulary import CLASS_NAMES

ROOM = (5.45, 4.4)  # default scene's room size, metres


def synthetic_task(spec: GridSpec, num_classes: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A plausible task map: 1-3 patches of ~0.3 m per class, 1% noise cells, ~70% coverage."""
    h, w = spec.shape
    probs = np.zeros((h, w, num_classes), dtype=np.float32)
    patch = max(1, int(np.ceil(0.3 / spec.resolution)))
    for c in range(1, num_classes):
        for _ in range(int(rng.integers(1, 4))):
            r, q = int(rng.integers(0, max(1, h - patch))), int(rng.integers(0, max(1, w - patch)))
            probs[r : r + patch, q : q + patch, c] = rng.uniform(0.3, 1.0)
    noise = rng.random((h, w, num_classes)) < 0.01
    probs[noise] = rng.uniform(0.0, 0.3, int(noise.sum())).astype(np.float32)
    probs[..., 0] = 0.0
    return probs, rng.random((h, w)) < 0.7


def time_memory(tasks: list, shape: tuple[int, int, int], ns: tuple[int, ...], runs: int) -> dict[str, dict]:
    """Median ms of one MemorialMap.add after n tasks, per decay mode."""
    out: dict[str, dict] = {}
    for decay in ("uniform", "observed"):
        mem = MemorialMap.empty(shape, 0.5, decay)  # type: ignore[arg-type]
        row: dict[str, float] = {}
        done = 0
        for n in ns:
            while done < n:
                mem.add(*tasks[done % len(tasks)])
                done += 1
            probs, cov = tasks[n % len(tasks)]
            row[str(n)] = round(median_ms(lambda mem=mem, probs=probs, cov=cov: mem.add(probs, cov), runs), 4)
            done += runs + 3
        out[decay] = row
    return out


def time_store(tasks: list, spec: GridSpec, ns: tuple[int, ...], runs: int, root: Path) -> dict[str, object]:
    """Store write, tracked get and untracked recompute times at each n, and record sizes."""
    num_classes = tasks[0][0].shape[2]
    result: dict[str, dict] = {"add_task_ms": {}, "add_task_2_tracked_ms": {}, "memorial_tracked_ms": {},
                               "recompute_other_lam_ms": {}}
    for label, tracked in (("add_task_ms", ()), ("add_task_2_tracked_ms", ((0.5, "uniform"), (0.5, "observed")))):
        path = root / f"{label}.db"
        with MemoryStore(path) as store:
            store.add_home("home", spec, num_classes)
            for lam, decay in tracked:
                store.track("home", lam, decay)
            i = 0
            for n in ns:
                while store.count("home") < n:
                    store.add_task("home", *tasks[i % len(tasks)])
                    i += 1
                if tracked:
                    result["memorial_tracked_ms"][str(n)] = round(
                        median_ms(lambda: store.memorial("home", 0.5), runs, 1), 3)
                    result["recompute_other_lam_ms"][str(n)] = round(
                        median_ms(lambda: store.memorial("home", 0.25), 3, 1), 3)
                probs, cov = tasks[i % len(tasks)]
                write = lambda p=probs, c=cov: store.add_task("home", p, c)  # noqa: E731
                result[label][str(n)] = round(median_ms(write, runs, 1), 3)
            count = store.count("home")
        db_bytes = path.stat().st_size  # after close: WAL checkpointed and removed
        result.setdefault("db_bytes_per_task", {})[label] = round(db_bytes / count)
    probs, cov = tasks[0]
    result["record_bytes"] = {
        "probs_raw_float32": probs.nbytes,
        "probs_zlib": len(encode_probs(probs)),
        "coverage_zlib_packbits": len(encode_coverage(cov)),
        "memory_state_raw_float64_S": probs.size * 8,
    }
    return result


def time_places(ns: tuple[int, ...], runs: int, receptacles: int = 16) -> dict[str, dict]:
    """Median ms of folding one task into place evidence, and of every place's presence, after n tasks."""
    rng = np.random.default_rng(0)
    names = tuple(f"receptacle_{i}" for i in range(receptacles))
    evidence = PlaceEvidence(names, len(CLASS_NAMES), PLACE_DECAY)
    prior = rng.uniform(0.0, 0.5, (receptacles, len(CLASS_NAMES)))

    def task() -> tuple[list[str], dict[str, list[int]]]:
        looked = [n for n in names if rng.random() < 0.6]
        return looked, {n: sorted({int(c) for c in rng.integers(1, len(CLASS_NAMES), 3)}) for n in looked}

    out: dict[str, dict] = {"add_ms": {}, "presence_ms": {}}
    for n in ns:
        while evidence.n < n:
            evidence.add(*task())
        looked, found = task()
        out["add_ms"][str(n)] = round(median_ms(lambda lk=looked, fd=found: evidence.add(lk, fd), runs), 4)
        out["presence_ms"][str(n)] = round(median_ms(lambda: evidence.presence(prior), runs), 4)
    return out


def measure(resolutions: tuple[float, ...], ns: tuple[int, ...], runs: int, root: Path) -> list[dict]:
    """Every measurement for each grid resolution."""
    rng = np.random.default_rng(0)
    out = []
    for res in resolutions:
        spec = GridSpec.covering(0.0, 0.0, *ROOM, res)
        shape = (*spec.shape, len(CLASS_NAMES))
        tasks = [synthetic_task(spec, len(CLASS_NAMES), rng) for _ in range(50)]
        sub = root / f"res{res}"
        sub.mkdir()
        out.append({
            "resolution_m": res,
            "map_shape": list(shape),
            "memory_add_ms": time_memory(tasks, shape, ns, runs),
            **time_store(tasks, spec, ns, runs, sub),
        })
    return out


def main() -> None:
    """Parse arguments, measure, print."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20, help="timed runs per measurement (median)")
    parser.add_argument("--n", type=int, nargs="+", default=[10, 100, 1000], help="numbers of finished tasks")
    parser.add_argument("--res", type=float, nargs="+", default=[0.25, 0.05], help="grid resolutions, metres")
    parser.add_argument("--dir", type=Path, default=None, help="where to put the store files (default: a temp dir)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(dir=args.dir) as tmp:
        grids = measure(tuple(args.res), tuple(sorted(args.n)), args.runs, Path(tmp))
    report = {"command": command_line(), "machine": machine(("numpy",)), "store_dir": str(args.dir or "tmp"),
              "grids": grids, "place_evidence": time_places(tuple(sorted(args.n)), args.runs)}
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"command: {report['command']}\nmachine: {report['machine']}")
    for g in grids:
        print(f"\ngrid {g['map_shape']} at {g['resolution_m']} m")
        for key, value in g.items():
            if key not in ("resolution_m", "map_shape"):
                print(f"  {key:<24} {value}")
    print("\nplace evidence (16 receptacles)")
    for key, value in report["place_evidence"].items():
        print(f"  {key:<24} {value}")


if __name__ == "__main__":
    main()
