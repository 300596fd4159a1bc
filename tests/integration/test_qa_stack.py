"""Question answering on the real distributed stack (lockstep) in a fixed arrangement of the default home.

The planning, manipulation and memory tests run the stack with the oracle detector (they test the
stack, and compare it with the fast path episode for episode); one stack runs with the learned
detector, the default, to show it answering end to end over the bus.
"""

from __future__ import annotations

import json
import queue
from collections.abc import Iterator
from pathlib import Path

import pytest

from bus.client import StackClient
from bus.session import Bus
from bus.settings import BusSettings
from iqa.record import Recorder
from support.endpoints import free_endpoint
from support.episodes import fixed_arrangement, local_episode
from support.stack import iqa, rrd_contents, running_stack
from world.arrangement import arrangement_to_dict
from world.scene import DEFAULT_SCENE, load_scene

pytestmark = pytest.mark.integration
SCENE = load_scene(DEFAULT_SCENE)


@pytest.fixture(scope="module")
def stack(tmp_path_factory) -> Iterator[tuple[str, Path]]:
    """The stack in lockstep mode, its world reset to the fixed arrangement."""
    # early stop from a memory of one task and for counting, so that the second task shows it
    env = {"IQA_SIM_BRIDGE_MODE": "lockstep", "IQA_PERCEPTION_DETECTOR": "oracle",
           "IQA_PLANNER_POLICY__EARLY_STOP_MIN_TASKS": "1",
           "IQA_PLANNER_POLICY__EARLY_STOP_COUNTING": "true"}
    with running_stack(free_endpoint(), tmp_path_factory.mktemp("qa"), env) as s:
        with Bus(BusSettings(endpoint=s[0]), "test_reset") as bus:
            StackClient(bus).reset(arrangement=arrangement_to_dict(fixed_arrangement(SCENE)))
        yield s


@pytest.fixture(scope="module")
def learned_stack(tmp_path_factory) -> Iterator[tuple[str, Path]]:
    """The stack in lockstep mode with its default (learned) detector (the planner waits longer for mapping:
    one torch inference per frame on a machine that other tests share can lag far behind the lockstep sim)."""
    run_dir = tmp_path_factory.mktemp("qa-learned")
    env = {"IQA_SIM_BRIDGE_MODE": "lockstep", "IQA_PLANNER_BARRIER_TIMEOUT": "120"}
    with running_stack(free_endpoint(), run_dir, env) as s:
        yield s


def reset(endpoint: str) -> None:
    with Bus(BusSettings(endpoint=endpoint), "test_reset") as bus:
        StackClient(bus).reset(arrangement=arrangement_to_dict(fixed_arrangement(SCENE)))


def ask(endpoint: str, question: str) -> dict:
    """`iqa ask --json` in its own process, on a freshly reset world."""
    reset(endpoint)
    out = iqa("ask", question, "--endpoint", endpoint, "--json", timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    return json.loads(out.stdout)


def test_memory_makes_the_second_task_shorter_with_early_stop(stack, tmp_path) -> None:
    rrd = tmp_path / "two_tasks.rrd"
    with Bus(BusSettings(endpoint=stack[0]), "test_recorder") as bus:
        recorder = Recorder(bus, rrd)  # what the robot thought over both tasks, checked below
        first = ask(stack[0], "How many spoons are there in the room?")
        # The fast path (the same cores in one process) gives the same episode as the distributed stack.
        local = local_episode("How many spoons are there in the room?")
        assert (local.answer, local.steps, local.visited) == (first["answer"], first["steps"], first["visited"])
        second = ask(stack[0], "How many spoons are there in the room?")
        recorder.close()
    assert first["answer"] == second["answer"] == "2"
    assert not first["early_stop"] and second["early_stop"]
    assert second["steps"] < first["steps"]
    entities, timelines = rrd_contents(rrd)
    assert {"/world/maps/occupancy", "/world/maps/semantic/spoon", "/world/maps/memorial/spoon",
            "/world/maps/memorial_of_the_asked_class", "/world/tracks", "/world/camera/image/detections",
            "/world/camera/image/color", "/world/camera/image/depth", "/world/estimate",
            "/plots/localisation_error_m", "/planner/planner", "/tasks/task_001", "/tasks/task_002"} <= entities
    assert "/tasks/task_003" not in entities and "/world/camera/image/labels" not in entities  # labels: on request
    assert {"sim_time", "task", "session_time"} <= set(timelines) and timelines["task"] > 100


def test_existence(stack) -> None:
    # a "no" searches the whole room, as the first count of the memory test above does; a "no" itself is asked on
    # the fast path (tests/unit/iqa/test_episode_local.py)
    assert ask(stack[0], "Is there an apple in the room?")["answer"] == "yes"


def test_containment_opens_the_microwave_with_the_arm(stack) -> None:
    result = ask(stack[0], "Is there a mug in the microwave?")
    assert result["answer"] == "yes" and result["type"] == "contains"
    got: queue.Queue = queue.Queue()
    with Bus(BusSettings(endpoint=stack[0]), "test_truth") as bus:
        bus.subscribe("sim/truth", got.put)
        bus.call("sim/step", __import__("schemas.types", fromlist=["new"]).new(
            "iqa_msgs/srv/StepSim_Request", duration=0.2), 30)
        truth = got.get(timeout=10).msg
    angles = dict(zip(truth.door_names, truth.door_angles, strict=True))
    assert angles["microwave"] > 0.5  # the hinge moved in DART


def test_mapping_serves_where_each_task_looked_and_what_it_found(stack) -> None:
    from services.mapping.messages import places_from_response
    from world.vocabulary import class_id

    with Bus(BusSettings(endpoint=stack[0]), "test_places") as bus:
        before = places_from_response(StackClient(bus).get_places(0.5), 0.5)  # folded from the store
    ask(stack[0], "Is there a mug in the microwave?")
    with Bus(BusSettings(endpoint=stack[0]), "test_places") as bus:
        client = StackClient(bus)
        evidence = places_from_response(client.get_places(0.5), 0.5)  # kept up to date by the task
        refolded = places_from_response(client.get_places(0.5 + 1e-12), 0.5)  # a decay not asked yet: folded anew
    microwave = int(evidence.index(["microwave"])[0])
    assert evidence.receptacles == tuple(r.name for r in SCENE.receptacles) and evidence.n == before.n + 1
    assert evidence.looked[microwave] >= 1.0 and evidence.found[microwave, class_id("mug")] >= 1.0  # this task's
    assert (evidence.found <= evidence.looked[:, None] + 1e-9).all()
    assert refolded.n == evidence.n and refolded.looked == pytest.approx(evidence.looked)
    assert refolded.found == pytest.approx(evidence.found)


def test_the_learned_detector_answers_over_the_bus(learned_stack) -> None:
    # the learned detector's answers over whole suites are the bench's (docs/results.md); here, its wiring
    endpoint, run_dir = learned_stack
    assert ask(endpoint, "Is there an apple in the room?")["answer"] == "yes"
    assert '"detector":"learned"' in (run_dir / "perception.log").read_text()
