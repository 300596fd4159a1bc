"""Scene files: validation errors, round trips and the solids of a scene."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from world.kitchen import generate_kitchen
from world.scene import (
    DOOR_REVEAL,
    SceneError,
    door_hinge,
    door_pose,
    load_scene,
    save_scene,
    scene_from_dict,
    scene_solids,
    scene_to_dict,
)
from world.vocabulary import class_id, decode_label


@pytest.fixture(scope="module")
def scene_dict() -> dict:
    """A valid scene as a plain dictionary."""
    return scene_to_dict(generate_kitchen(seed=1, name="test"))


def _write(tmp_path: Path, data: dict | str) -> Path:
    path = tmp_path / "kitchen.yaml"
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
    return path


def _error(tmp_path: Path, data: dict | str) -> str:
    with pytest.raises(SceneError) as info:
        load_scene(_write(tmp_path, data))
    return str(info.value)


def test_bad_yaml(tmp_path: Path) -> None:
    msg = _error(tmp_path, "format: memorial-iqa/scene\nroom: [1, 2\n")
    assert "kitchen.yaml" in msg and "invalid YAML" in msg


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match="cannot read"):
        load_scene(tmp_path / "nope.yaml")


def test_wrong_format_and_version(tmp_path: Path, scene_dict: dict) -> None:
    assert "format" in _error(tmp_path, {**scene_dict, "format": "other"})
    assert "version" in _error(tmp_path, {**scene_dict, "version": 7})


def test_missing_field(tmp_path: Path, scene_dict: dict) -> None:
    d = copy.deepcopy(scene_dict)
    del d["furniture"][0]["size"]
    assert "furniture[0].size: Field required" in _error(tmp_path, d)


def test_negative_size(tmp_path: Path, scene_dict: dict) -> None:
    d = copy.deepcopy(scene_dict)
    d["furniture"][2]["size"][1] = -0.3
    msg = _error(tmp_path, d)
    assert msg.endswith("kitchen.yaml: furniture[2].size: each extent must be > 0 (got -0.3)")


def test_bad_color_and_extra_field(tmp_path: Path, scene_dict: dict) -> None:
    d = copy.deepcopy(scene_dict)
    d["containers"][0]["color"] = [1.5, 0, 0]
    d["furniture"][0]["colour"] = [1, 0, 0]
    msg = _error(tmp_path, d)
    assert "containers[0].color: each color component must be in 0..1" in msg
    assert "furniture[0].colour" in msg


def test_habits_not_summing(tmp_path: Path, scene_dict: dict) -> None:
    d = copy.deepcopy(scene_dict)
    d["habits"]["egg"] = {k: v * 0.9 for k, v in d["habits"]["egg"].items()}
    assert "habits.egg: probabilities sum to 0.9" in _error(tmp_path, d)


def test_habits_unknown_class_and_receptacle(tmp_path: Path, scene_dict: dict) -> None:
    d = copy.deepcopy(scene_dict)
    d["habits"]["banana"] = {"fridge": 1.0}
    assert "habits.banana: unknown object class" in _error(tmp_path, d)
    d = copy.deepcopy(scene_dict)
    d["habits"]["egg"] = {"oven": 1.0}
    assert "habits.egg.oven: unknown receptacle" in _error(tmp_path, d)
    d = copy.deepcopy(scene_dict)
    del d["habits"]["mug"]
    assert "habits: missing object classes mug" in _error(tmp_path, d)


def test_object_must_fit_receptacle(tmp_path: Path, scene_dict: dict) -> None:
    d = copy.deepcopy(scene_dict)
    d["habits"]["lettuce"] = {"microwave": 1.0}
    d["receptacles"] = [dict(r, size=[r["size"][0], r["size"][1], 0.1]) if r["name"] == "microwave" else r
                        for r in d["receptacles"]]
    assert "habits.lettuce.microwave: a lettuce does not fit" in _error(tmp_path, d)


def test_unknown_receptacle_class(tmp_path: Path, scene_dict: dict) -> None:
    d = copy.deepcopy(scene_dict)
    d["receptacles"][0]["kind"] = "oven"
    assert "receptacles[0].kind: unknown receptacle class 'oven'" in _error(tmp_path, d)


def test_duplicate_names_and_unknown_container(tmp_path: Path, scene_dict: dict) -> None:
    d = copy.deepcopy(scene_dict)
    d["furniture"][1]["name"] = d["furniture"][0]["name"]
    assert "duplicate name" in _error(tmp_path, d)
    d = copy.deepcopy(scene_dict)
    i = next(i for i, r in enumerate(d["receptacles"]) if r["container"])
    d["receptacles"][i]["container"] = "pantry"
    assert f"receptacles[{i}].container: unknown container 'pantry'" in _error(tmp_path, d)


def test_region_outside_room(tmp_path: Path, scene_dict: dict) -> None:
    d = copy.deepcopy(scene_dict)
    d["furniture"][0]["center"][0] = -1.0
    assert "furniture[0]" in _error(tmp_path, d) and "outside the room" in _error(tmp_path, d)
    d = copy.deepcopy(scene_dict)
    d["dock"]["x"] = 100.0
    assert "dock" in _error(tmp_path, d)


def test_round_trip(tmp_path: Path, scene_dict: dict) -> None:
    scene = scene_from_dict(scene_dict)
    assert scene_to_dict(scene) == scene_dict
    path = tmp_path / "out.yaml"
    save_scene(scene, path)
    assert load_scene(path) == scene


def test_scene_solids_names_and_labels(scene_dict: dict) -> None:
    scene = scene_from_dict(scene_dict)
    solids = {s.name: s for s in scene_solids(scene)}
    assert len(solids) == len(scene_solids(scene))
    assert solids["floor"].label == 0 and solids["floor"].pose[2, 3] < 0
    assert sum(n.startswith("wall") for n in solids) == 4
    for f in scene.furniture:
        want = class_id(f.receptacle_class) if f.receptacle_class else 0
        assert decode_label(solids[f.name].label) == (want, 0)
    for c in scene.containers:
        for part in ("back", "left", "right", "top", "bottom", "door", "handle"):
            assert decode_label(solids[f"{c.name}/{part}"].label) == (class_id(c.kind), 0)


def _local(c, T: np.ndarray) -> np.ndarray:
    """Position of a pose's origin in a container's body frame."""
    yaw = c.yaw
    R = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    xy = R.T @ (T[:2, 3] - np.array(c.center[:2]))
    return np.array([xy[0], xy[1], T[2, 3] - c.center[2]])


@pytest.mark.parametrize("hinge", ["left", "right"])
def test_door_opens_outward(scene_dict: dict, hinge: str) -> None:
    scene = scene_from_dict(scene_dict)
    c = scene.containers[0]
    c = c.model_copy(update={"door": c.door.model_copy(update={"hinge": hinge})})
    h = door_hinge(c)
    leaf0, handle0 = door_pose(h, 0.0)
    p0 = _local(c, leaf0)
    side = -1 if hinge == "left" else 1
    # closed, the leaf covers the front but for the reveal at its free edge
    assert p0 == pytest.approx([c.size[0] / 2 - c.wall / 2, side * DOOR_REVEAL / 2, 0.0], abs=1e-9)
    assert h.leaf_size[0] == pytest.approx(c.size[1] - DOOR_REVEAL)
    assert _local(c, handle0)[0] > c.size[0] / 2  # the handle stands off the outer face
    leaf90, _ = door_pose(h, math.pi / 2)
    p90 = _local(c, leaf90)
    assert p90[0] == pytest.approx(c.size[0] / 2 + h.leaf_size[0] / 2, abs=1e-9)  # swung out in front
    assert side * p90[1] > c.size[1] / 2 - c.wall - 1e-9  # the leaf stays on the hinge side
    assert np.linalg.det(h.T_world_hinge[:3, :3]) == pytest.approx(1.0)


def test_solids_follow_door_angles(scene_dict: dict) -> None:
    scene = scene_from_dict(scene_dict)
    c = scene.containers[0]
    h = door_hinge(c)
    solids = {s.name: s for s in scene_solids(scene, {c.name: 1.0})}
    leaf, handle = door_pose(h, 1.0)
    assert np.allclose(solids[f"{c.name}/door"].pose, leaf)
    assert np.allclose(solids[f"{c.name}/handle"].pose, handle)
    assert solids[f"{c.name}/door"].size == h.leaf_size
    # a revolute joint about the hinge axis gives the same leaf pose
    axis = h.T_world_hinge[:3, 2]
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R = np.eye(3) + math.sin(1.0) * K + (1 - math.cos(1.0)) * K @ K
    leaf0, _ = door_pose(h, 0.0)
    pivot = h.T_world_hinge[:3, 3]
    assert np.allclose(R @ (leaf0[:3, 3] - pivot) + pivot, leaf[:3, 3])
    with pytest.raises(ValueError, match="unknown container"):
        scene_solids(scene, {"nope": 0.5})
    with pytest.raises(ValueError, match="outside"):
        scene_solids(scene, {c.name: -0.5})
