"""The doors the arm left open survive a restart of manipulation, and only while the simulation went on."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from services.manipulation.door_memory import DoorFileError, DoorMemory, load_doors, save_doors
from services.manipulation.sequence import DoorState


def opened() -> dict[str, DoorState]:
    T = np.eye(4)
    T[:3, 3] = (0.1, -0.2, 0.3)
    return {"fridge": DoorState(math.radians(80), T)}


def test_a_restarted_service_takes_the_doors_back_if_the_simulation_went_on(tmp_path) -> None:
    path = tmp_path / "doors.json"
    before = DoorMemory(path)
    before.doors.update(opened())
    before.keep(12.5)
    assert oct(path.stat().st_mode & 0o777) == "0o600"
    after = DoorMemory(path)  # the restarted service: nothing known until its first clock
    assert after.doors == {}
    after.on_clock(12.7)
    assert set(after.doors) == {"fridge"} and after.doors["fridge"].angle == pytest.approx(math.radians(80))
    np.testing.assert_array_equal(after.doors["fridge"].T_handle_tool, opened()["fridge"].T_handle_tool)


def test_a_clock_behind_the_last_change_means_a_reset_since_and_every_door_closed(tmp_path) -> None:
    path = tmp_path / "doors.json"
    save_doors(path, 12.5, opened())
    after = DoorMemory(path)
    after.on_clock(0.3)  # the simulator was reset or restarted
    after.on_clock(20.0)  # only the first clock decides
    assert after.doors == {}


def test_a_new_task_forgets_the_doors_on_disk_too(tmp_path) -> None:
    path = tmp_path / "doors.json"
    memory = DoorMemory(path)
    memory.doors.update(opened())
    memory.keep(5.0)
    memory.forget(0.1)
    assert load_doors(path) == (0.1, {})


@pytest.mark.parametrize("text", ["{", '{"format": "other"}', json.dumps(
    {"format": "memorial-iqa/doors", "version": 1, "t": 1.0, "doors": {"fridge": {"angle": "nan",
                                                                                   "T_handle_tool": [0] * 16}}}),
    json.dumps({"format": "memorial-iqa/doors", "version": 1, "t": 1.0, "doors": {"fridge": {"angle": 1.0,
                                                                                             "T_handle_tool": [0]}}})])
def test_a_bad_door_file_is_refused_with_its_name_and_the_doors_taken_for_closed(tmp_path, text: str) -> None:
    path = tmp_path / "doors.json"
    path.write_text(text)
    with pytest.raises(DoorFileError, match="doors.json"):
        load_doors(path)
    memory = DoorMemory(path)
    memory.on_clock(2.0)
    assert memory.doors == {}
