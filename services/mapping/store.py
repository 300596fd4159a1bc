"""Per-home persistent store of finished tasks' semantic maps, with an incremental memorial-map cache.

One SQLite file (stdlib sqlite3) in WAL mode with ``synchronous=FULL``. Each write is one
``BEGIN IMMEDIATE … COMMIT`` transaction, so a process killed at any moment loses no committed task
and leaves no half-written one; a task insert also updates, in the same transaction, the running
(S, W) of every λ registered with :meth:`MemoryStore.track`.

Tables
------
``homes(name, spec, num_classes, created)``: the home's fixed GridSpec as JSON and the class count C.
``tasks(home, seq, meta, probs, coverage, created)``: seq = 1..n in finishing order; ``meta`` free-form
JSON (e.g. the arrangement seed); ``probs`` = zlib of the little-endian float32 bytes of the (H, W, C)
map (lossless); ``coverage`` = zlib of ``np.packbits`` of the (H, W) bool coverage, row-major.
``memory_state(home, lam, decay, n, S, W)``: running sums after the first n tasks, raw little-endian
float64 (dense and rewritten on every insert, so not compressed). zlib's adler32 checks every task
blob when it is decoded; every blob's length is checked against the home's shape.
"""

from __future__ import annotations

import dataclasses
import json
import sqlite3
import zlib
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from services.mapping.memory import Decay, MemorialMap, check_decay, check_lam
from world.grid import GridSpec
from world.vocabulary import CLASS_NAMES

APPLICATION_ID = 0x4D454D31  # "MEM1"
SCHEMA_VERSION = 1
ZLIB_LEVEL = 6

SCHEMA = """
CREATE TABLE IF NOT EXISTS homes (
    name TEXT PRIMARY KEY,
    spec TEXT NOT NULL,
    num_classes INTEGER NOT NULL,
    created TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS tasks (
    home TEXT NOT NULL REFERENCES homes(name),
    seq INTEGER NOT NULL,
    meta TEXT NOT NULL,
    probs BLOB NOT NULL,
    coverage BLOB NOT NULL,
    created TEXT NOT NULL,
    PRIMARY KEY (home, seq)
);
CREATE TABLE IF NOT EXISTS memory_state (
    home TEXT NOT NULL REFERENCES homes(name),
    lam REAL NOT NULL,
    decay TEXT NOT NULL,
    n INTEGER NOT NULL,
    S BLOB NOT NULL,
    W BLOB NOT NULL,
    PRIMARY KEY (home, lam, decay)
);
"""


class MemoryStoreError(RuntimeError):
    """The store file cannot be opened or holds data that does not decode."""


@dataclass(frozen=True)
class Home:
    """A home: its fixed grid and number of classes C."""

    name: str
    spec: GridSpec
    num_classes: int
    created: str

    @property
    def map_shape(self) -> tuple[int, int, int]:
        """Shape (H, W, C) of this home's semantic maps."""
        return (*self.spec.shape, self.num_classes)


@dataclass(frozen=True)
class TaskRecord:
    """One finished task as stored: seq (1-based, in order), map, coverage and metadata."""

    home: str
    seq: int
    probs: np.ndarray  # float32 (H, W, C)
    coverage: np.ndarray  # bool (H, W)
    meta: dict[str, Any]
    created: str


def _now() -> str:
    """Current UTC time, ISO 8601."""
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def _spec_json(spec: GridSpec) -> str:
    """Canonical JSON of a GridSpec."""
    return json.dumps(dataclasses.asdict(spec), sort_keys=True)


def encode_probs(probs: np.ndarray) -> bytes:
    """zlib of the little-endian float32 bytes of a map."""
    return zlib.compress(np.ascontiguousarray(probs, dtype="<f4").tobytes(), ZLIB_LEVEL)


def encode_coverage(coverage: np.ndarray) -> bytes:
    """zlib of the packed bits of a bool (H, W) coverage."""
    return zlib.compress(np.packbits(np.ascontiguousarray(coverage, dtype=bool).ravel()).tobytes(), ZLIB_LEVEL)


def _inflate(blob: bytes, nbytes: int, what: str) -> bytes:
    """Decompress a blob and check its length, raising MemoryStoreError otherwise."""
    try:
        raw = zlib.decompress(blob)
    except zlib.error as e:
        raise MemoryStoreError(f"{what}: corrupt blob ({e})") from None
    if len(raw) != nbytes:
        raise MemoryStoreError(f"{what}: blob holds {len(raw)} bytes, expected {nbytes}")
    return raw


def decode_probs(blob: bytes, shape: tuple[int, int, int], what: str = "probs") -> np.ndarray:
    """Inverse of encode_probs (a writable float32 array)."""
    raw = _inflate(blob, 4 * int(np.prod(shape)), what)
    return np.frombuffer(raw, dtype="<f4").astype(np.float32).reshape(shape)


def decode_coverage(blob: bytes, shape: tuple[int, int], what: str = "coverage") -> np.ndarray:
    """Inverse of encode_coverage."""
    cells = shape[0] * shape[1]
    raw = _inflate(blob, (cells + 7) // 8, what)
    return np.unpackbits(np.frombuffer(raw, dtype=np.uint8), count=cells).astype(bool).reshape(shape)


def _encode_f8(a: np.ndarray) -> bytes:
    """Little-endian float64 bytes (uncompressed: running sums are dense and rewritten every task)."""
    return np.ascontiguousarray(a, dtype="<f8").tobytes()


def _decode_f8(blob: bytes, shape: tuple[int, ...], what: str) -> np.ndarray:
    """Inverse of _encode_f8, checking the length."""
    nbytes = 8 * int(np.prod(shape, dtype=np.int64))
    if len(blob) != nbytes:
        raise MemoryStoreError(f"{what}: blob holds {len(blob)} bytes, expected {nbytes}")
    return np.frombuffer(blob, dtype="<f8").astype(np.float64).reshape(shape)


def validate_task(home: Home, probs: np.ndarray, coverage: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A task's (probs float32, coverage bool), raising ValueError with the reason if they are not valid."""
    probs = np.asarray(probs)
    coverage = np.asarray(coverage)
    shape = home.map_shape
    if probs.shape != shape:
        raise ValueError(f"home {home.name!r}: probs has shape {probs.shape}, the home's maps are {shape} (H, W, C)")
    if not np.issubdtype(probs.dtype, np.floating):
        raise ValueError(f"home {home.name!r}: probs must be a float array (float32), got dtype {probs.dtype}")
    probs = probs.astype(np.float32, copy=False)
    if not np.isfinite(probs).all():
        raise ValueError(f"home {home.name!r}: probs holds {int((~np.isfinite(probs)).sum())} non-finite values")
    if probs.size and (probs.min() < 0.0 or probs.max() > 1.0):
        raise ValueError(
            f"home {home.name!r}: probs must lie in [0, 1], got range [{probs.min():g}, {probs.max():g}]"
        )
    if coverage.shape != shape[:2]:
        raise ValueError(f"home {home.name!r}: coverage has shape {coverage.shape}, expected {shape[:2]} (H, W)")
    if coverage.dtype != np.bool_:
        raise ValueError(f"home {home.name!r}: coverage must be a bool array, got dtype {coverage.dtype}")
    return probs, coverage


class MemoryStore:
    """SQLite store of the finished tasks of each home, and the memorial map computed from them."""

    def __init__(self, path: str | Path, timeout: float = 30.0, shared: bool = False) -> None:
        """Open (creating if absent) the store at path, raising MemoryStoreError naming it if unusable.

        `shared=True` lets several threads use the connection; the caller must then serialise the calls.
        """
        self.path = Path(path)
        try:
            self._db = sqlite3.connect(self.path, timeout=timeout, isolation_level=None,
                                       check_same_thread=not shared)
        except sqlite3.Error as e:
            raise MemoryStoreError(f"cannot open memorial store {self.path}: {e}") from None
        try:
            self._setup()
        except sqlite3.DatabaseError as e:
            self._db.close()
            raise MemoryStoreError(f"cannot open memorial store {self.path}: {e}") from None
        except MemoryStoreError:
            self._db.close()
            raise

    def _setup(self) -> None:
        """Check the file is ours (or new), set WAL + synchronous=FULL and create the tables."""
        db = self._db
        app_id = db.execute("PRAGMA application_id").fetchone()[0]
        tables = db.execute("SELECT count(*) FROM sqlite_master").fetchone()[0]
        if app_id != APPLICATION_ID and (app_id != 0 or tables):
            raise MemoryStoreError(f"{self.path} is an SQLite database but not a memorial store")
        self.journal_mode = db.execute("PRAGMA journal_mode=WAL").fetchone()[0]
        db.execute("PRAGMA synchronous=FULL")
        db.execute("PRAGMA foreign_keys=ON")
        if app_id == 0:
            with self._write():
                db.execute(f"PRAGMA application_id={APPLICATION_ID}")
                db.execute(f"PRAGMA user_version={SCHEMA_VERSION}")
                for stmt in SCHEMA.split(";"):
                    if stmt.strip():
                        db.execute(stmt)
        version = db.execute("PRAGMA user_version").fetchone()[0]
        if version != SCHEMA_VERSION:
            raise MemoryStoreError(f"{self.path}: store schema version {version}, this code reads {SCHEMA_VERSION}")

    def close(self) -> None:
        """Close the connection."""
        self._db.close()

    def __enter__(self) -> MemoryStore:
        """Context manager entry."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Close on exit."""
        self.close()

    @contextmanager
    def _write(self) -> Iterator[sqlite3.Connection]:
        """One write transaction (BEGIN IMMEDIATE … COMMIT), rolled back on any error."""
        self._db.execute("BEGIN IMMEDIATE")
        try:
            yield self._db
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")

    @contextmanager
    def _read(self) -> Iterator[sqlite3.Connection]:
        """One read transaction: a consistent snapshot for several queries."""
        self._db.execute("BEGIN")
        try:
            yield self._db
        finally:
            self._db.execute("COMMIT")

    # homes

    def add_home(self, name: str, spec: GridSpec, num_classes: int = len(CLASS_NAMES)) -> Home:
        """Register a home with its grid and class count (idempotent if identical; ValueError if different)."""
        if not isinstance(spec, GridSpec):
            raise ValueError(f"spec must be a GridSpec, got {type(spec).__name__}")
        if int(num_classes) < 2:
            raise ValueError(f"num_classes must be ≥ 2 (index 0 is unused), got {num_classes}")
        with self._write() as db:
            row = db.execute("SELECT spec, num_classes FROM homes WHERE name = ?", (name,)).fetchone()
            if row is None:
                db.execute("INSERT INTO homes VALUES (?, ?, ?, ?)", (name, _spec_json(spec), int(num_classes), _now()))
            elif json.loads(row[0]) != json.loads(_spec_json(spec)) or row[1] != int(num_classes):
                raise ValueError(
                    f"home {name!r} already exists with spec {row[0]} and {row[1]} classes; "
                    f"refusing spec {_spec_json(spec)} with {num_classes} classes"
                )
        return self.home(name)

    def home(self, name: str) -> Home:
        """The registered home of that name (ValueError naming the known homes if absent)."""
        row = self._db.execute("SELECT spec, num_classes, created FROM homes WHERE name = ?", (name,)).fetchone()
        if row is None:
            raise ValueError(f"unknown home {name!r}; known homes: {self.homes() or 'none'}")
        return Home(name, GridSpec(**json.loads(row[0])), int(row[1]), row[2])

    def homes(self) -> list[str]:
        """Names of the registered homes."""
        return [r[0] for r in self._db.execute("SELECT name FROM homes ORDER BY name")]

    def remove_home(self, name: str) -> None:
        """Forget a home: its tasks, memorial caches and grid (ValueError if unknown)."""
        self.home(name)
        with self._write() as db:
            for table, key in (("tasks", "home"), ("memory_state", "home"), ("homes", "name")):
                db.execute(f"DELETE FROM {table} WHERE {key} = ?", (name,))

    # tasks

    def add_task(self, home: str, probs: np.ndarray, coverage: np.ndarray, meta: dict[str, Any] | None = None) -> int:
        """Store one finished task and update the tracked memorial caches atomically; return its seq. A task whose
        meta names a `task_id` already stored for the home is not stored again: its seq is returned (a caller that
        lost the reply may retry)."""
        h = self.home(home)
        probs, coverage = validate_task(h, probs, coverage)
        meta_json = json.dumps(meta or {}, sort_keys=True, allow_nan=False)
        probs_blob, cov_blob = encode_probs(probs), encode_coverage(coverage)
        task_id = (meta or {}).get("task_id")
        with self._write() as db:
            if task_id:
                known = db.execute("SELECT seq FROM tasks WHERE home = ? AND json_extract(meta, '$.task_id') = ?",
                                   (home, str(task_id))).fetchone()
                if known is not None:
                    return int(known[0])
            seq = db.execute("SELECT coalesce(max(seq), 0) + 1 FROM tasks WHERE home = ?", (home,)).fetchone()[0]
            db.execute(
                "INSERT INTO tasks VALUES (?, ?, ?, ?, ?, ?)", (home, seq, meta_json, probs_blob, cov_blob, _now())
            )
            for lam, decay in db.execute("SELECT lam, decay FROM memory_state WHERE home = ?", (home,)).fetchall():
                state = self._load_state(h, lam, decay)
                if state is not None and state.n == seq - 1:
                    state.add(probs, coverage)
                else:  # stale cache (not written by this code): rebuild it from the tasks
                    state = self._recompute(h, lam, decay)
                self._save_state(home, state)
        return int(seq)

    def count(self, home: str) -> int:
        """Number of finished tasks stored for the home."""
        self.home(home)
        return int(self._db.execute("SELECT count(*) FROM tasks WHERE home = ?", (home,)).fetchone()[0])

    def _decode_row(self, h: Home, row: tuple) -> TaskRecord:
        """A TaskRecord from a (seq, meta, probs, coverage, created) row."""
        seq, meta, probs, cov, created = row
        what = f"{self.path}: home {h.name!r} task {seq}"
        return TaskRecord(
            h.name,
            int(seq),
            decode_probs(probs, h.map_shape, f"{what} probs"),
            decode_coverage(cov, h.map_shape[:2], f"{what} coverage"),
            json.loads(meta),
            created,
        )

    def iter_tasks(self, home: str) -> Iterator[TaskRecord]:
        """The home's tasks in order, decoded one at a time."""
        h = self.home(home)
        cur = self._db.execute(
            "SELECT seq, meta, probs, coverage, created FROM tasks WHERE home = ? ORDER BY seq", (home,)
        )
        for row in cur:
            yield self._decode_row(h, row)

    def metas(self, home: str) -> list[dict[str, Any]]:
        """The meta of each of the home's tasks in order, without decoding their maps."""
        self.home(home)
        with self._read():
            rows = self._db.execute("SELECT meta FROM tasks WHERE home = ? ORDER BY seq", (home,)).fetchall()
        return [json.loads(meta) for (meta,) in rows]

    def tasks(self, home: str) -> list[TaskRecord]:
        """All the home's tasks in order (seq 1..n)."""
        with self._read():
            return list(self.iter_tasks(home))

    def task(self, home: str, seq: int) -> TaskRecord:
        """One task by seq (ValueError if absent)."""
        h = self.home(home)
        row = self._db.execute(
            "SELECT seq, meta, probs, coverage, created FROM tasks WHERE home = ? AND seq = ?", (home, int(seq))
        ).fetchone()
        if row is None:
            raise ValueError(f"home {home!r} has no task {seq} (it has {self.count(home)})")
        return self._decode_row(h, row)

    # memorial map

    def _recompute(self, h: Home, lam: float, decay: Decay) -> MemorialMap:
        """(S, W) folded from the stored tasks in order (O(n·H·W·C))."""
        state = MemorialMap.empty(h.map_shape, lam, decay)
        for rec in self.iter_tasks(h.name):
            state.add(rec.probs, rec.coverage)
        return state

    def _load_state(self, h: Home, lam: float, decay: str) -> MemorialMap | None:
        """The cached (S, W) row, or None."""
        row = self._db.execute(
            "SELECT n, S, W FROM memory_state WHERE home = ? AND lam = ? AND decay = ?", (h.name, lam, decay)
        ).fetchone()
        if row is None:
            return None
        what = f"{self.path}: home {h.name!r} memory_state λ={lam} {decay}"
        w_shape = () if decay == "uniform" else h.map_shape[:2]
        S = _decode_f8(row[1], h.map_shape, f"{what} S")
        W = _decode_f8(row[2], w_shape, f"{what} W")
        return MemorialMap(lam, decay, S, W, int(row[0]))  # type: ignore[arg-type]

    def _save_state(self, home: str, state: MemorialMap) -> None:
        """Insert or replace the cached (S, W) row (inside a write transaction)."""
        self._db.execute(
            "INSERT OR REPLACE INTO memory_state VALUES (?, ?, ?, ?, ?, ?)",
            (home, state.lam, state.decay, state.n, _encode_f8(state.S), _encode_f8(state.W)),
        )

    def track(self, home: str, lam: float, decay: Decay = "uniform") -> None:
        """Keep the running (S, W) of this λ and mode up to date with each task insert."""
        h = self.home(home)
        lam, decay = check_lam(lam), check_decay(decay)
        with self._write() as db:
            n = db.execute("SELECT count(*) FROM tasks WHERE home = ?", (home,)).fetchone()[0]
            state = self._load_state(h, lam, decay)
            if state is None or state.n != n:
                self._save_state(home, self._recompute(h, lam, decay))

    def untrack(self, home: str, lam: float, decay: Decay = "uniform") -> None:
        """Stop tracking this λ and mode (drops its cache row)."""
        with self._write() as db:
            db.execute("DELETE FROM memory_state WHERE home = ? AND lam = ? AND decay = ?", (home, float(lam), decay))

    def tracked(self, home: str) -> list[tuple[float, str, int]]:
        """(λ, decay, n) of each cached state of the home."""
        rows = self._db.execute("SELECT lam, decay, n FROM memory_state WHERE home = ? ORDER BY lam, decay", (home,))
        return [(float(lam), decay, int(n)) for lam, decay, n in rows]

    def state(self, home: str, lam: float, decay: Decay = "uniform") -> MemorialMap:
        """Running (S, W) after all stored tasks: from the cache when consistent, else recomputed."""
        h = self.home(home)
        lam, decay = check_lam(lam), check_decay(decay)
        with self._read() as db:
            n = db.execute("SELECT count(*) FROM tasks WHERE home = ?", (home,)).fetchone()[0]
            cached = self._load_state(h, lam, decay)
            if cached is not None and cached.n == n:
                return cached
            return self._recompute(h, lam, decay)

    def memorial(self, home: str, lam: float, decay: Decay = "uniform") -> np.ndarray:
        """The memorial map M* (float32 (H, W, C)) for the next task of the home (zeros for λ = 1)."""
        h = self.home(home)
        if check_lam(lam) >= 1.0:
            return np.zeros(h.map_shape, dtype=np.float32)
        return self.state(home, lam, decay).value()
