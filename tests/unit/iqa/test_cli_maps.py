"""`iqa maps show`: a picture of a class's memorial map over the tasks of a store; clear refusals."""

from __future__ import annotations

import numpy as np

from services.mapping.store import MemoryStore
from support.stack import iqa
from world.grid import GridSpec


def test_maps_show_writes_a_png_and_refuses_bad_input(tmp_path) -> None:
    db = tmp_path / "memory.sqlite"
    store = MemoryStore(db)
    store.add_home("home", GridSpec(0.0, 0.0, 0.25, 8, 6), 21)
    for i in range(3):
        probs = np.zeros((6, 8, 21), dtype=np.float32)
        probs[2, i, 9] = 1.0
        store.add_task("home", probs, np.ones((6, 8), dtype=bool), {"i": i})
    out = tmp_path / "apple.png"
    ok = iqa("maps", "show", "apple", "--store", str(db), "--home", "home", "--out", str(out))
    assert ok.returncode == 0, ok.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = iqa("maps", "show", "banana", "--store", str(db), "--home", "home")
    assert bad.returncode != 0 and "banana" in bad.stderr
    missing = iqa("maps", "show", "apple", "--store", str(tmp_path / "none.sqlite"))
    assert missing.returncode != 0 and "no memorial store" in missing.stderr
    lam = iqa("maps", "show", "apple", "--store", str(db), "--home", "home", "--lambda", "0")
    assert lam.returncode != 0 and "lambda" in lam.stderr
