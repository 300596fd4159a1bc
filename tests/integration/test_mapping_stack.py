"""Mapping on the real stack: odometry against truth, occupancy, oracle detections, memory of two tasks."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from bus.client import StackClient
from bus.rosmsg import pose_matrix, to_seconds
from bus.session import Bus
from bus.settings import BusSettings
from services.mapping.messages import grid_spec, semantic_layers
from support.endpoints import free_endpoint
from support.stack import running_stack
from world.arrangement import arrangement_to_dict, sample_arrangement
from world.geometry import pose_xyz_yaw
from world.scene import DEFAULT_SCENE, load_scene, scene_solids
from world.vocabulary import CLASS_IDS

pytestmark = pytest.mark.integration
SCENE = load_scene(DEFAULT_SCENE)
ROUTE = [(1.6, 3.03, 0.16), (1.6, 3.03, -1.4), (1.6, 2.5, -1.57)]  # forward, turn right, forward (free floor)


class Recorder:
    """Keeps every message of some topics by stamp."""

    def __init__(self, bus: Bus, topics: tuple[str, ...]) -> None:
        self.lock = threading.Lock()
        self.msgs: dict[str, list] = {t: [] for t in topics}
        for t in topics:
            bus.subscribe(t, lambda s, t=t: self._add(t, s.msg))

    def _add(self, topic: str, msg) -> None:
        with self.lock:
            self.msgs[topic].append(msg)

    def get(self, topic: str) -> list:
        with self.lock:
            return list(self.msgs[topic])


@pytest.fixture(scope="module")
def stack(tmp_path_factory) -> Iterator[tuple[str, Path]]:
    """The stack in lockstep mode on a private port."""
    env = {"IQA_SIM_BRIDGE_MODE": "lockstep", "IQA_PERCEPTION_DETECTOR": "oracle"}  # maps under test, not perception
    with running_stack(free_endpoint(), tmp_path_factory.mktemp("mapstack"), env) as s:
        yield s


def dock() -> np.ndarray:
    return pose_xyz_yaw(SCENE.dock.x, SCENE.dock.y, 0.0, SCENE.dock.yaw)


def test_route_odometry_occupancy_detections_and_memory(stack) -> None:
    endpoint, _ = stack
    with Bus(BusSettings(endpoint=endpoint), "test_mapping") as bus:
        client = StackClient(bus)
        rec = Recorder(bus, ("odom", "sim/truth", "perception/detections", "tf"))
        arrangement = sample_arrangement(SCENE, 3)
        client.reset(arrangement=arrangement_to_dict(arrangement))
        assert client.begin_task("default", "t1", dock()) == 0
        motion = client.follow_path(ROUTE, vmax=0.4)
        assert motion.success, motion.message
        client.wait_integrated(motion.end_time)

        # Odometry against sim truth at the same stamps.
        truth = {round(to_seconds(m.header.stamp), 3): pose_matrix(m.robot_pose) for m in rec.get("sim/truth")}
        errors = []
        for m in rec.get("odom"):
            t = round(to_seconds(m.header.stamp), 3)
            if t in truth:
                est = dock() @ pose_matrix(m.pose.pose)  # odom = the dock pose in map
                errors.append(np.linalg.norm(est[:2, 3] - truth[t][:2, 3]))
        assert len(errors) > 20
        assert max(errors) < 0.05, f"odometry error up to {max(errors):.3f} m"

        # The occupancy grid marks furniture and walls, not free floor.
        occ = client.get_map("occupancy").occupancy
        spec = grid_spec(occ.info)
        data = np.asarray(occ.data).reshape(spec.shape)
        xs, ys = spec.centers()
        occupied = data >= 65
        assert occupied.sum() > 50
        near_solid = np.zeros(spec.shape, dtype=bool)
        for s in scene_solids(SCENE):
            if s.name == "floor" or s.pose[2, 3] - s.size[2] / 2 > 0.3:  # above laser height
                continue
            T = np.linalg.inv(s.pose)
            lx = T[0, 0] * xs + T[0, 1] * ys + T[0, 3]
            ly = T[1, 0] * xs + T[1, 1] * ys + T[1, 3]
            near_solid |= (np.abs(lx) <= s.size[0] / 2 + 0.1) & (np.abs(ly) <= s.size[1] / 2 + 0.1)
        assert (occupied & near_solid).sum() / occupied.sum() > 0.95

        # Oracle detections put the known objects in the right semantic cells.
        sem = semantic_layers(client.get_map("semantic").semantic)
        objects = [d for m in rec.get("perception/detections") for d in m.detections if d.class_id <= 13]
        assert objects, "the route saw no object"
        truth_xy = {}
        for o in arrangement.objects:
            truth_xy.setdefault(CLASS_IDS[o.cls], []).append((o.x, o.y))
        for d in objects:
            dist = min(np.hypot(d.position.x - x, d.position.y - y) for x, y in truth_xy[d.class_id])
            assert dist < 0.1, f"{d.class_name} detected {dist:.2f} m from any true one"
        seen_cls = {d.class_id for d in objects}
        for c in seen_cls:
            r, col, _ = sem.spec.cells_of(np.array(truth_xy[c]))
            assert sem.probs[r, col, c].max() > 0.3
        first = client.finish_task({"arrangement_seed": 3})

        # A second task: the memorial map holds both.
        client.reset(arrangement=arrangement_to_dict(sample_arrangement(SCENE, 4)))
        assert client.begin_task("default", "t2", dock()) == 1
        motion = client.follow_path(list(reversed(ROUTE[:2])) + [(SCENE.dock.x, SCENE.dock.y, SCENE.dock.yaw)])
        client.wait_integrated(motion.end_time)
        second = client.finish_task({"arrangement_seed": 4})
        assert (first, second) == (1, 2)
        memorial = semantic_layers(client.get_map("memorial", 0.5).semantic)
        assert memorial.tasks == 2 and memorial.kind == "memorial"
        assert memorial.probs.max() > 0.0
