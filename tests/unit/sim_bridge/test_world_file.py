"""The simulated home on disk: a restarted sim_bridge comes back to the scene and arrangement it last loaded."""

from __future__ import annotations

import json
import stat
import threading

import pytest

from bus.session import Bus
from schemas import registry
from schemas.types import new
from services.sim_bridge.node import SimBridgeNode
from services.sim_bridge.settings import SimBridgeSettings
from services.sim_bridge.worldfile import WorldFileError, load_world, save_world
from world.arrangement import arrangement_to_dict, sample_arrangement
from world.scene import DEFAULT_SCENE, load_scene

SCENE = load_scene(DEFAULT_SCENE)


def test_a_home_round_trips_and_only_its_owner_reads_it(tmp_path) -> None:
    arrangement = sample_arrangement(SCENE, 7)
    path = tmp_path / "state" / "world.json"
    save_world(path, SCENE, arrangement)
    scene, back = load_world(path)
    assert scene.name == SCENE.name and arrangement_to_dict(back) == arrangement_to_dict(arrangement)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600 and not path.with_name("world.json.tmp").exists()
    save_world(path, SCENE, None)
    assert load_world(path)[1] is None


@pytest.mark.parametrize("text", ["", "{", "[]", '{"format": "other", "version": 1}',
                                  '{"format": "memorial-iqa/sim-world", "version": 1, "scene_yaml": "a: [", '
                                  '"arrangement": null}',
                                  '{"format": "memorial-iqa/sim-world", "version": 1, "scene_yaml": "{}", '
                                  '"arrangement": null}'])
def test_a_bad_world_file_is_refused_naming_it(tmp_path, text: str) -> None:
    path = tmp_path / "world.json"
    path.write_text(text)
    with pytest.raises(WorldFileError, match="world file .*world.json"):
        load_world(path)


def _node(settings: SimBridgeSettings) -> tuple[SimBridgeNode, Bus, threading.Event]:
    stop = threading.Event()
    return SimBridgeNode(Bus(settings.bus, "sim_bridge"), settings, stop), Bus(settings.bus, "client"), stop


def _close(node: SimBridgeNode, client: Bus, stop: threading.Event) -> None:
    stop.set()
    node.thread.join(5)
    client.close()
    node.bus.close()


def test_a_restarted_bridge_comes_back_to_the_home_it_last_loaded(bus_settings, tmp_path) -> None:
    path = tmp_path / "world.json"
    settings = SimBridgeSettings(bus=bus_settings, mode="lockstep", world_file=path)
    arrangement = sample_arrangement(SCENE, 11)
    node, client, stop = _node(settings)
    try:
        client.call("sim/reset", new(f"{registry.RESET_SIM}_Request", scene_yaml="",
                                     arrangement_json=json.dumps(arrangement_to_dict(arrangement))), 30)
    finally:
        _close(node, client, stop)
    again, client, stop = _node(settings)  # what supervisord does after a crash
    try:
        assert arrangement_to_dict(again.core.sim.arrangement) == arrangement_to_dict(arrangement)
        assert again.core.time == 0.0
    finally:
        _close(again, client, stop)
    path.write_text("{ not json")
    fresh, client, stop = _node(settings)  # a corrupt file: the settings' home, and a warning
    try:
        assert fresh.core.sim.arrangement.seed == settings.arrangement_seed
    finally:
        _close(fresh, client, stop)
