"""Manipulation plans from the arm of the latest clock, however late the bus brings its joint states."""

from __future__ import annotations

import threading
from types import SimpleNamespace

import numpy as np

from bus.session import Bus
from services.manipulation.node import ManipulationNode
from services.manipulation.settings import ManipulationSettings
from services.sim_bridge.messages import clock, joint_state
from world.robot import ARM_JOINTS


def sample(msg) -> SimpleNamespace:
    return SimpleNamespace(msg=msg)


def test_a_plan_starts_from_the_joint_states_of_the_latest_clock_even_when_they_come_after_it(bus_settings,
                                                                                              tmp_path) -> None:
    settings = ManipulationSettings(bus=bus_settings, door_file=tmp_path / "doors.json", pose_timeout=30.0)
    zeros = np.zeros(len(ARM_JOINTS))
    with Bus(bus_settings, "manipulation_test") as bus:
        node = ManipulationNode(bus, settings)
        node._on_joints(sample(joint_state(1.00, list(ARM_JOINTS), zeros, zeros)))
        node._on_clock(sample(clock(2.00)))  # the clock of the end of a motion came first
        late = threading.Timer(0.3, node._on_joints, [sample(joint_state(2.00, list(ARM_JOINTS), zeros + 0.5,
                                                                           zeros))])
        late.start()
        try:
            np.testing.assert_array_equal(node._arm_at(None), zeros + 0.5)  # waited for it, not the 1.00 s angles
        finally:
            late.cancel()
        node.driver.last_end = 1.5  # within a primitive: the angles of its last command's end
        np.testing.assert_array_equal(node._arm_at(node.driver.last_end), zeros + 0.5)
