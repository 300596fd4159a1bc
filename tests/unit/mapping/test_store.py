"""MemoryStore: round trip, memorial maps vs the pure math, tracked caches, bad input, processes, crashes."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

from services.mapping.memory import MemorialMap, closed_form
from services.mapping.store import MemoryStore, MemoryStoreError
from world.grid import GridSpec

REPO = Path(__file__).resolve().parents[3]
SPEC = GridSpec(0.0, 0.0, 0.25, width=7, height=5)
C = 6
SHAPE = (5, 7, C)


def task_of(seq: int, shape: tuple[int, int, int] = SHAPE) -> tuple[np.ndarray, np.ndarray]:
    """A deterministic task map and coverage for a seq."""
    rng = np.random.default_rng(seq)
    probs = rng.random(shape, dtype=np.float32)
    probs[rng.random(shape) < 0.7] = 0.0
    return probs, rng.random(shape[:2]) < 0.6


def crc_of(probs: np.ndarray, coverage: np.ndarray) -> int:
    """Checksum of a task's arrays."""
    return zlib.crc32(coverage.tobytes(), zlib.crc32(probs.tobytes()))


@pytest.fixture
def store(tmp_path: Path) -> MemoryStore:
    """A store with one home."""
    s = MemoryStore(tmp_path / "memory.db")
    s.add_home("kitchen", SPEC, C)
    yield s
    s.close()


def fill(store: MemoryStore, n: int, home: str = "kitchen") -> list[tuple[np.ndarray, np.ndarray]]:
    """Add tasks 1..n and return their arrays."""
    out = []
    for seq in range(1, n + 1):
        probs, cov = task_of(seq)
        assert store.add_task(home, probs, cov, {"arrangement_seed": seq}) == seq
        out.append((probs, cov))
    return out


def test_round_trip_bit_exact_in_order(store: MemoryStore) -> None:
    arrays = fill(store, 6)
    recs = store.tasks("kitchen")
    assert [r.seq for r in recs] == list(range(1, 7)) and store.count("kitchen") == 6
    for rec, (probs, cov) in zip(recs, arrays, strict=True):
        assert rec.probs.dtype == np.float32 and rec.coverage.dtype == np.bool_
        np.testing.assert_array_equal(rec.probs, probs)
        np.testing.assert_array_equal(rec.coverage, cov)
        assert rec.meta == {"arrangement_seed": rec.seq}
    np.testing.assert_array_equal(store.task("kitchen", 3).probs, arrays[2][0])
    assert store.metas("kitchen") == [{"arrangement_seed": seq} for seq in range(1, 7)]  # without the maps


def test_homes(store: MemoryStore) -> None:
    assert store.add_home("kitchen", SPEC, C).spec == SPEC  # idempotent
    with pytest.raises(ValueError, match="already exists"):
        store.add_home("kitchen", GridSpec(0.0, 0.0, 0.25, width=8, height=5), C)
    with pytest.raises(ValueError, match="already exists"):
        store.add_home("kitchen", SPEC, C + 1)
    with pytest.raises(ValueError, match="unknown home 'attic'"):
        store.count("attic")
    store.add_home("lab", GridSpec(1.0, 2.0, 0.05, width=3, height=4), C)
    assert store.homes() == ["kitchen", "lab"]
    assert store.count("lab") == 0 and store.home("lab").map_shape == (4, 3, C)


@pytest.mark.parametrize("decay", ["uniform", "observed"])
def test_memorial_equals_pure_math(store: MemoryStore, decay: str) -> None:
    arrays = fill(store, 9)
    maps, covs = [a[0] for a in arrays], [a[1] for a in arrays]
    for lam in (0.25, 0.5, 0.75):
        mem = MemorialMap.empty(SHAPE, lam, decay)  # type: ignore[arg-type]
        for m, c in arrays:
            mem.add(m, c)
        got = store.memorial("kitchen", lam, decay)  # type: ignore[arg-type]
        np.testing.assert_array_equal(got, mem.value())
        ref = closed_form(maps, lam, covs if decay == "observed" else None)
        np.testing.assert_allclose(got, ref, atol=1e-6)
    assert not store.memorial("kitchen", 1.0).any()


def test_empty_home_memorial_is_zeros(store: MemoryStore) -> None:
    store.track("kitchen", 0.5)
    m = store.memorial("kitchen", 0.5)
    assert m.shape == SHAPE and m.dtype == np.float32 and not m.any()


def test_tracked_cache_equals_recomputation(store: MemoryStore) -> None:
    fill(store, 3)
    store.track("kitchen", 0.5)
    store.track("kitchen", 0.25, "observed")
    store.track("kitchen", 0.5)  # idempotent
    for seq in range(4, 9):
        probs, cov = task_of(seq)
        store.add_task("kitchen", probs, cov)
        assert sorted(store.tracked("kitchen")) == [(0.25, "observed", seq), (0.5, "uniform", seq)]
        for lam, decay in ((0.5, "uniform"), (0.25, "observed")):
            cached = store.state("kitchen", lam, decay)  # type: ignore[arg-type]
            fresh = MemorialMap.empty(SHAPE, lam, decay)  # type: ignore[arg-type]
            for rec in store.tasks("kitchen"):
                fresh.add(rec.probs, rec.coverage)
            assert cached.n == fresh.n == seq
            np.testing.assert_array_equal(cached.S, fresh.S)
            np.testing.assert_array_equal(cached.W, fresh.W)
    store.untrack("kitchen", 0.5)
    assert store.tracked("kitchen") == [(0.25, "observed", 8)]


def test_stale_cache_is_not_used(store: MemoryStore, tmp_path: Path) -> None:
    fill(store, 4)
    store.track("kitchen", 0.5)
    want = store.memorial("kitchen", 0.5)
    with sqlite3.connect(tmp_path / "memory.db") as db:
        db.execute("UPDATE memory_state SET n = 2")
    np.testing.assert_array_equal(store.memorial("kitchen", 0.5), want)
    probs, cov = task_of(5)
    store.add_task("kitchen", probs, cov)  # rebuilds the stale row
    assert store.tracked("kitchen") == [(0.5, "uniform", 5)]


def test_bad_tasks_refused(store: MemoryStore) -> None:
    probs, cov = task_of(1)
    cases = [
        (probs[:, :6], cov, "probs has shape"),
        (probs, cov[:4], "coverage has shape"),
        (probs.astype(np.int32), cov, "float array"),
        (probs, cov.astype(np.uint8), "bool array"),
        (np.where(probs > 0.5, np.nan, probs).astype(np.float32), cov, "non-finite"),
        (probs + 1.0, cov, r"in \[0, 1\]"),
        (probs - 1.0, cov, r"in \[0, 1\]"),
    ]
    for p, c, msg in cases:
        with pytest.raises(ValueError, match=msg):
            store.add_task("kitchen", p, c)
    with pytest.raises(ValueError, match="unknown home"):
        store.add_task("attic", probs, cov)
    with pytest.raises(ValueError):
        store.add_task("kitchen", probs, cov, {"x": float("nan")})
    assert store.count("kitchen") == 0
    assert store.add_task("kitchen", probs.astype(np.float64), cov) == 1  # float64 is stored as float32


def test_bad_files_named_in_error(tmp_path: Path) -> None:
    junk = tmp_path / "junk.db"
    junk.write_bytes(os.urandom(8192))
    with pytest.raises(MemoryStoreError, match=str(junk)):
        MemoryStore(junk)
    other = tmp_path / "other.db"
    with sqlite3.connect(other) as db:
        db.execute("CREATE TABLE t (x)")
    with pytest.raises(MemoryStoreError, match=f"{other}.*not a memorial store"):
        MemoryStore(other)
    missing = tmp_path / "no" / "such" / "dir.db"
    with pytest.raises(MemoryStoreError, match=str(missing)):
        MemoryStore(missing)


def test_corrupt_blob_is_reported(store: MemoryStore, tmp_path: Path) -> None:
    fill(store, 2)
    with sqlite3.connect(tmp_path / "memory.db") as db:
        db.execute("UPDATE tasks SET probs = ? WHERE seq = 2", (b"garbage",))
    with pytest.raises(MemoryStoreError, match="task 2 probs"):
        store.tasks("kitchen")


def test_second_process_sees_tasks(store: MemoryStore, tmp_path: Path) -> None:
    fill(store, 4)
    store.track("kitchen", 0.5)
    code = (
        "import sys, json; from services.mapping.store import MemoryStore\n"
        "s = MemoryStore(sys.argv[1])\n"
        "print(json.dumps([s.count('kitchen'), float(s.memorial('kitchen', 0.5).sum())]))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "memory.db")],
        cwd=REPO, capture_output=True, text=True, timeout=60, check=True,
    )
    count, total = json.loads(out.stdout)
    assert count == 4
    assert total == pytest.approx(float(store.memorial("kitchen", 0.5).sum()), rel=1e-6)


CHILD = """
import sys, zlib
import numpy as np
from world.grid import GridSpec
from services.mapping.store import MemoryStore
spec = GridSpec(0.0, 0.0, 0.25, width=7, height=5)
s = MemoryStore(sys.argv[1])
s.add_home("kitchen", spec, 6)
s.track("kitchen", 0.5)
s.track("kitchen", 0.25, "observed")
print("ready", flush=True)
while True:
    seq = s.count("kitchen") + 1
    rng = np.random.default_rng(seq)
    probs = rng.random((5, 7, 6), dtype=np.float32)
    probs[rng.random((5, 7, 6)) < 0.7] = 0.0
    cov = rng.random((5, 7)) < 0.6
    crc = zlib.crc32(cov.tobytes(), zlib.crc32(probs.tobytes()))
    got = s.add_task("kitchen", probs, cov, {"seq": seq, "crc": crc})
    assert got == seq
    print(f"done {got}", flush=True)
"""


def test_crash_loses_no_finished_task(tmp_path: Path) -> None:
    path = tmp_path / "crash.db"
    rng = np.random.default_rng(12345)
    reported: set[int] = set()
    for _ in range(10):
        child = subprocess.Popen(
            [sys.executable, "-c", CHILD, str(path)], cwd=REPO, stdout=subprocess.PIPE, text=True
        )
        assert child.stdout is not None
        assert child.stdout.readline().strip() == "ready"
        time.sleep(float(rng.uniform(0.05, 0.4)))
        child.send_signal(signal.SIGKILL)
        out, _ = child.communicate(timeout=30)
        assert child.returncode == -signal.SIGKILL
        reported |= {int(line.split()[1]) for line in out.splitlines() if line.startswith("done ")}
        check_store(path, reported)
    assert reported, "the child finished no task before being killed"


def check_store(path: Path, reported: set[int]) -> None:
    """Every reported task is present and intact, seqs are 1..n, the caches match n."""
    with MemoryStore(path) as s:
        recs = s.tasks("kitchen")
        seqs = [r.seq for r in recs]
        assert seqs == list(range(1, len(recs) + 1))
        assert reported <= set(seqs)
        for rec in recs:
            probs, cov = task_of(rec.seq)
            assert rec.probs.shape == SHAPE and rec.coverage.shape == SHAPE[:2]
            np.testing.assert_array_equal(rec.probs, probs)
            np.testing.assert_array_equal(rec.coverage, cov)
            assert rec.meta == {"seq": rec.seq, "crc": crc_of(rec.probs, rec.coverage)}
        for lam, decay, n in s.tracked("kitchen"):
            assert n == len(recs)
            fresh = MemorialMap.empty(SHAPE, lam, decay)  # type: ignore[arg-type]
            for rec in recs:
                fresh.add(rec.probs, rec.coverage)
            np.testing.assert_array_equal(s.state("kitchen", lam, decay).S, fresh.S)  # type: ignore[arg-type]


def test_a_task_id_is_stored_once_and_a_retry_gets_its_seq(store: MemoryStore) -> None:
    fill(store, 2)
    probs, cov = task_of(3)
    assert store.add_task("kitchen", probs, cov, {"task_id": "a1b2"}) == 3
    other, other_cov = task_of(4)
    assert store.add_task("kitchen", other, other_cov, {"task_id": "a1b2"}) == 3  # a retry after a lost reply
    assert store.count("kitchen") == 3
    np.testing.assert_array_equal(store.task("kitchen", 3).probs, probs)
    assert store.add_task("kitchen", other, other_cov, {"task_id": "c3d4"}) == 4


def test_a_write_ahead_log_cut_anywhere_keeps_every_task_before_the_cut(tmp_path: Path) -> None:
    import shutil

    path = tmp_path / "wal.db"
    s = MemoryStore(path)
    s.add_home("kitchen", SPEC, C)
    s.track("kitchen", 0.5, "uniform")
    fill_meta = [s.add_task("kitchen", *task_of(seq), {"seq": seq, "crc": crc_of(*task_of(seq))})
                 for seq in range(1, 9)]
    assert fill_meta == list(range(1, 9))
    wal = path.with_name(path.name + "-wal")
    assert wal.exists() and wal.stat().st_size > 0  # the tasks are in the log, not yet in the database file
    size = wal.stat().st_size
    survivors = []
    for k, cut in enumerate(np.linspace(0, size, 20).astype(int)):
        copy = tmp_path / f"cut{k}.db"
        shutil.copy(path, copy)
        shutil.copy(wal, copy.with_name(copy.name + "-wal"))
        with open(copy.with_name(copy.name + "-wal"), "r+b") as f:
            f.truncate(int(cut))
        with MemoryStore(copy) as cut_store:  # opens, whatever the cut
            kept = cut_store.count("kitchen") if "kitchen" in cut_store.homes() else 0
        if kept:
            check_store(copy, set())  # seqs 1..n contiguous, every task intact, caches consistent
        survivors.append(kept)
    s.close()
    assert survivors == sorted(survivors) and survivors[0] == 0 and survivors[-1] == 8  # longer logs keep more
    assert len(set(survivors)) > 4  # cuts fell between tasks
