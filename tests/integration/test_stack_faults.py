"""Faults at start: a service that cannot start stays down with its reason, and `iqa up` names it."""

from __future__ import annotations

import time

import pytest

from support.endpoints import free_endpoint
from support.stack import iqa, status

pytestmark = pytest.mark.integration


def test_a_service_that_cannot_start_stays_down_and_up_names_it(tmp_path) -> None:
    store = tmp_path / "memory.sqlite"
    store.write_bytes(b"not a database " * 100)
    endpoint, run_dir = free_endpoint(), tmp_path / "stack"
    up = iqa("up", "--endpoint", endpoint, "--run-dir", str(run_dir), env={"IQA_MAPPING_MEMORY__STORE": str(store)})
    try:
        assert up.returncode == 1, up.stdout + up.stderr
        assert "cannot start mapping" in up.stderr and "file is not a database" in up.stderr
        assert "Traceback" not in up.stderr
        first = status(endpoint, run_dir)["mapping"]
        time.sleep(3.0)  # a restart loop would have started it again by now
        rows = status(endpoint, run_dir)
        assert rows["mapping"]["state"] == first["state"] == "EXITED"
        assert "cannot open memorial store" in rows["mapping"]["detail"]
        assert all(rows[n]["state"] == "RUNNING" for n in ("router", "sim_bridge", "planner"))
    finally:
        iqa("down", "--endpoint", endpoint, "--run-dir", str(run_dir))
