"""The sim_bridge node over a real loopback bus: lockstep stepping, services and their errors."""

from __future__ import annotations

import json
import threading

import pytest

from bus.paths import path_msg
from bus.rosmsg import to_seconds
from bus.session import Bus, ServiceFailed
from schemas import registry
from schemas.types import new
from services.sim_bridge.node import SimBridgeNode
from services.sim_bridge.settings import SimBridgeSettings
from world.arrangement import arrangement_to_dict, sample_arrangement


@pytest.fixture
def lockstep_node(bus_settings):
    """A sim_bridge node in lockstep mode and a client bus."""
    stop = threading.Event()
    settings = SimBridgeSettings(bus=bus_settings, mode="lockstep")
    server = Bus(bus_settings, "sim_bridge")
    node = SimBridgeNode(server, settings, stop)
    client = Bus(bus_settings, "client")
    yield node, client
    stop.set()
    node.thread.join(5)
    client.close()
    server.close()


def step(client: Bus, duration: float):
    return client.call("sim/step", new(f"{registry.STEP_SIM}_Request", duration=duration), timeout=30)


def test_lockstep_time_advances_only_when_asked(lockstep_node) -> None:
    node, client = lockstep_node
    first = to_seconds(step(client, 0.5).end_time)
    assert first == pytest.approx(0.5, abs=1e-6)
    assert node.core.time == pytest.approx(0.5, abs=1e-6)  # idle: no steps between calls
    assert to_seconds(step(client, 0.25).end_time) == pytest.approx(0.75, abs=1e-6)
    with pytest.raises(ServiceFailed, match="duration must be in"):
        step(client, -1.0)


@pytest.mark.parametrize("duration", [float("nan"), float("inf"), 1e308, 3601.0])
def test_a_hostile_step_is_refused_at_once_and_the_next_one_works(lockstep_node, duration: float) -> None:
    node, client = lockstep_node
    before = node.core.time
    with pytest.raises(ServiceFailed, match="duration must be in"):
        step(client, duration)
    assert to_seconds(step(client, 0.1).end_time) == pytest.approx(before + 0.1, abs=1e-6)


def test_hostile_paths_and_trajectories_get_a_clear_error(lockstep_node) -> None:
    _, client = lockstep_node
    nan = float("nan")
    for path, speed in (([(nan, 0.0, 0.0)], 0.4), ([(1e308, 0.0, 0.0)], 0.4), ([(1.0, 1.0, 0.0)], nan)):
        req = new(f"{registry.FOLLOW_PATH}_Request", path=path_msg(path), max_linear_speed=speed,
                  max_angular_speed=1.0)
        with pytest.raises(ServiceFailed, match="finite"):
            client.call("base/follow_path", req, timeout=30)
    with pytest.raises(ServiceFailed, match="outside"):
        client.call("gripper/command", new(f"{registry.SET_GRIPPER}_Request", opening=nan), timeout=30)


def test_follow_path_service_replies_with_end_time(lockstep_node) -> None:
    node, client = lockstep_node
    x, y, yaw = node.core.sim.robot.base_pose()
    import math

    req = new(f"{registry.FOLLOW_PATH}_Request", path=path_msg([(x + 0.3 * math.cos(yaw), y + 0.3 * math.sin(yaw),
                                                                yaw)]), max_linear_speed=0.4, max_angular_speed=1.0)
    resp = client.call("base/follow_path", req, timeout=60)
    assert resp.success, resp.message
    assert resp.distance_travelled == pytest.approx(0.3, abs=0.03)
    assert to_seconds(resp.end_time) == pytest.approx(node.core.time, abs=1e-6) and node.core.time > 0.5
    empty = new(f"{registry.FOLLOW_PATH}_Request", path=path_msg([]), max_linear_speed=0.4, max_angular_speed=1.0)
    with pytest.raises(ServiceFailed, match="no poses"):
        client.call("base/follow_path", empty, timeout=10)


def test_reset_loads_an_arrangement_and_refuses_a_bad_one(lockstep_node) -> None:
    node, client = lockstep_node
    step(client, 0.2)
    arr = sample_arrangement(node.core.sim.scene, 7)
    req = new(f"{registry.RESET_SIM}_Request", scene_yaml="", arrangement_json=json.dumps(arrangement_to_dict(arr)))
    resp = client.call("sim/reset", req, timeout=30)
    assert resp.success and to_seconds(resp.end_time) == 0.0
    assert node.core.sim.arrangement == arr
    bad = new(f"{registry.RESET_SIM}_Request", scene_yaml="", arrangement_json='{"scene_name": 3}')
    with pytest.raises(ServiceFailed, match="arrangement"):
        client.call("sim/reset", bad, timeout=30)
    broken_scene = new(f"{registry.RESET_SIM}_Request", scene_yaml="room: [1, 2", arrangement_json="")
    with pytest.raises(ServiceFailed):
        client.call("sim/reset", broken_scene, timeout=30)
    assert node.core.sim.arrangement == arr  # nothing was lost by the bad requests


def test_door_grasp_out_of_reach_is_reported(lockstep_node) -> None:
    node, client = lockstep_node
    name = next(iter(node.core.sim.hinges))
    resp = client.call("gripper/door_grasp", new(f"{registry.DOOR_GRASP}_Request", container=name, grasp=True))
    assert not resp.success and "out of reach" in resp.message
    with pytest.raises(ServiceFailed, match="no container"):
        client.call("gripper/door_grasp", new(f"{registry.DOOR_GRASP}_Request", container="nope", grasp=True))
