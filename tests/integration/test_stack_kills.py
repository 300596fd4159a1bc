"""Processes killed and stopped under a question, on one lockstep stack with oracle eyes.

Each round asks a long question (a count searches the whole room), waits until the planner is on it, kills one
of the six processes (router included) at a seeded random moment, and then checks what docs/faults.md promises:
the asker gets an error within the bound, the process comes back (a new pid, every token up), the memory holds
exactly what it held before the failed question, and the next question is answered right.
"""

from __future__ import annotations

import copy
import json
import os
import queue
import random
import signal
import sqlite3
import subprocess
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from bus.client import StackClient
from bus.liveliness import TokenWatch
from bus.posetrack import PoseTracker
from bus.rosmsg import time_msg
from bus.session import Bus
from bus.settings import BusSettings
from iqa.launch import load_stack
from schemas import registry
from schemas.registry import SERVICE_PROCESSES, ServiceName, TopicName
from schemas.types import encode, new
from services.mapping.messages import semantic_layers
from support import mutator
from support.endpoints import free_endpoint
from support.episodes import fixed_arrangement
from support.stack import IQA, ROOT, running_stack, status
from world.arrangement import arrangement_to_dict
from world.scene import DEFAULT_SCENE, load_scene

pytestmark = pytest.mark.integration

SEED = 36
PROCESSES = ("router", *SERVICE_PROCESSES)
KILLS = int(os.environ.get("IQA_KILL_ROUNDS", "1"))  # per process: six kills in `make test`, more on request
ERROR_BOUND = 20.0  # s from the kill to the asker's error (docs/faults.md)
LONG_QUESTION = "How many spoons are there in the room?"
SHORT_QUESTION = "Is there an apple in the room?"
SCENE = load_scene(DEFAULT_SCENE)
ARRANGEMENT = arrangement_to_dict(fixed_arrangement(SCENE))


@dataclass
class Stack:
    """The stack under test, its memory store, and one watching client."""

    endpoint: str
    run_dir: Path
    store: Path
    bus: Bus
    watch: TokenWatch
    busy: threading.Event

    def pid(self, name: str) -> int:
        return int(status(self.endpoint, self.run_dir)[name]["pid"])

    def tasks(self) -> list[tuple[int, str]]:
        """(seq, meta) of every finished task in the memory store, read-only."""
        with sqlite3.connect(f"file:{self.store}?mode=ro", uri=True, timeout=30) as db:
            return list(db.execute("SELECT seq, meta FROM tasks ORDER BY seq"))

    def home_objects(self) -> set[tuple[str, str]]:
        """(class, receptacle) of every object the simulator holds now (from one sim/truth after a short step)."""
        return {(o.cls, o.receptacle) for o in truth_after_step(self).objects}

    def reset(self) -> None:
        StackClient(self.bus, timeout=60).reset(arrangement=ARRANGEMENT)

    def asker(self, question: str) -> subprocess.Popen:
        self.busy.clear()
        return subprocess.Popen([*IQA, "ask", question, "--endpoint", self.endpoint, "--json"], cwd=ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def wait_all_up(self, timeout: float = 90.0) -> None:
        missing = self.watch.wait_all(timeout)
        assert not missing, f"not back after {timeout:.0f} s: {missing}"


@pytest.fixture(scope="module")
def stack(tmp_path_factory) -> Iterator[Stack]:
    tmp = tmp_path_factory.mktemp("kills")
    store = tmp / "memory.sqlite"
    env = {"IQA_SIM_BRIDGE_MODE": "lockstep", "IQA_PERCEPTION_DETECTOR": "oracle",
           "IQA_MAPPING_MEMORY__STORE": str(store),
           "IQA_PLANNER_POLICY__EARLY_STOP": "false"}  # the count searches the whole room, however full the memory
    endpoint = free_endpoint()
    with running_stack(endpoint, tmp / "stack", env) as (_, run_dir), Bus(BusSettings(endpoint=endpoint),
                                                                             "test_kills") as bus:
        busy = threading.Event()

        def on_status(sample) -> None:
            if sample.msg.service == "planner" and sample.msg.state == "busy":
                busy.set()

        bus.subscribe(TopicName.STATUS, on_status)
        watch = TokenWatch(bus, list(SERVICE_PROCESSES))
        s = Stack(endpoint, run_dir, store, bus, watch, busy)
        s.wait_all_up()
        answer_right(s)  # the store exists and holds one task before the first kill
        yield s
        watch.close()


def answer_right(s: Stack) -> None:
    """The short question, on a freshly reset world, answered right."""
    s.reset()
    out = s.asker(SHORT_QUESTION)
    stdout, stderr = out.communicate(timeout=300)
    assert out.returncode == 0, stdout + stderr
    assert json.loads(stdout)["answer"] == "yes"


def fail_under(s: Stack, name: str, harm, delay: float) -> tuple[str, float]:
    """Ask the long question, `harm` the process `name` `delay` s into it; the asker's error and its latency."""
    s.reset()
    before = s.tasks()
    asker = s.asker(LONG_QUESTION)
    assert s.busy.wait(60), "the planner never started on the question"
    time.sleep(delay)
    harmed = time.monotonic()
    harm()
    _, stderr = asker.communicate(timeout=300)
    latency = time.monotonic() - harmed
    assert asker.returncode != 0, f"the question survived harm to {name}"
    assert stderr.startswith("error: ") and "Traceback" not in stderr, stderr
    s.wait_all_up()
    assert s.tasks() == before, f"the memory changed under a failed question (harm to {name})"
    return stderr.strip(), latency


def schedule() -> list[tuple[str, float]]:
    """Which process dies in each round and how far into the question: seeded."""
    rng = random.Random(SEED)
    names = [name for name in PROCESSES for _ in range(KILLS)]
    rng.shuffle(names)
    return [(name, rng.uniform(0.2, 2.5)) for name in names]


@pytest.mark.timeout(600 * KILLS)  # six kills, each with its recovery and a question: ~2.5 min on a busy machine;
# a hang is caught by each step's own bound (ERROR_BOUND, the asker's 300 s), not by this
def test_every_process_killed_under_a_question_fails_it_cleanly_and_comes_back(stack) -> None:
    latencies = []
    for name, delay in schedule():
        pid = stack.pid(name)
        error, latency = fail_under(stack, name, lambda pid=pid: os.kill(pid, signal.SIGKILL), delay)
        latencies.append(latency)
        print(f"kill {name:12s} {delay:4.1f} s into the question: error after {latency:4.1f} s: {error[:110]}")
        assert latency <= ERROR_BOUND, f"{name}: the asker waited {latency:.1f} s for: {error}"
        # the planner names the process that went down; a dead planner or router ends the asker's own call
        assert (name in error) if name not in ("router", "planner") else error.startswith("error: qa/ask: "), error
        assert stack.pid(name) != pid
        if name == "sim_bridge":  # it comes back to the home it had, not to its settings' arrangement
            assert stack.home_objects() == {(o["cls"], o["receptacle"]) for o in ARRANGEMENT["objects"]}
        answer_right(stack)
    print(f"kill → error latency: max {max(latencies):.1f} s, median {sorted(latencies)[len(latencies) // 2]:.1f} s")


def test_a_mapping_stopped_past_the_lease_fails_the_question_then_recovers(stack) -> None:
    pid = stack.pid("mapping")
    lease = BusSettings().lease_ms / 1000.0

    resume = threading.Timer(lease + 3.0, os.kill, (pid, signal.SIGCONT))

    def stop_then_continue() -> None:
        os.kill(pid, signal.SIGSTOP)
        resume.start()

    error, latency = fail_under(stack, "mapping", stop_then_continue, 1.0)
    assert "mapping" in error and latency <= ERROR_BOUND, (error, latency)
    print(f"stop mapping for {lease + 3.0:.0f} s: error after {latency:.1f} s: {error[:110]}")
    resume.join()  # the router dropped it at the lease; continued, it joins again
    stack.wait_all_up()
    assert stack.pid("mapping") == pid  # the same process, continued and joined again
    answer_right(stack)


# per subscribed key; the benchmark run sets more: IQA_FLOOD_MUTANTS=1000 pytest -s -k hostile tests/integration/...
MUTANTS = int(os.environ.get("IQA_FLOOD_MUTANTS", "200"))
WARM_UP = 40  # mutants per key before the memory is measured: the first huge messages raise buffers once
RSS_GROWTH = 50 * 2**20  # bytes a process may grow by under the flood


def subscribed_topics() -> list[str]:
    """Every topic some process of the stack subscribes to."""
    return sorted({t for proc in load_stack().processes.values() for t in proc.subscribes})


def rss(pid: int) -> int:
    """Resident set size of a process (bytes), from /proc."""
    line = next(x for x in Path(f"/proc/{pid}/status").read_text().splitlines() if x.startswith("VmRSS:"))
    return int(line.split()[1]) * 1024


def real_samples(s: Stack, topics: list[str]) -> dict[str, object]:
    """One decoded sample of each topic from the running stack (a reset and a short step make them)."""
    got: dict[str, object] = {}
    subs = [s.bus.subscribe(t, lambda sample, t=t: got.setdefault(t, sample.msg)) for t in topics]
    try:
        s.reset()
        for _ in range(10):
            s.bus.call(ServiceName.SIM_STEP, new(f"{registry.STEP_SIM}_Request", duration=0.3), 30)
            if set(got) >= set(topics):
                return got
            time.sleep(0.5)
        raise AssertionError(f"no sample of {sorted(set(topics) - set(got))}")
    finally:
        for sub in subs:
            sub.close()


def assert_maps_sane(s: Stack) -> None:
    client = StackClient(s.bus, timeout=30)
    for kind, lam in (("semantic", 0.0), ("memorial", 0.5)):
        layers = semantic_layers(client.get_map(kind, lam).semantic)
        assert np.isfinite(layers.probs).all() and layers.probs.min() >= 0 and layers.probs.max() <= 1, kind
    occupancy = np.asarray(client.get_map("occupancy").occupancy.data)
    assert occupancy.min() >= -1 and occupancy.max() <= 100


def test_hostile_messages_on_every_subscribed_key_leave_the_stack_answering(stack) -> None:
    topics = subscribed_topics()
    bases = real_samples(stack, topics)
    pids = {name: stack.pid(name) for name in SERVICE_PROCESSES}
    start = {name: rss(pid) for name, pid in pids.items()}
    rng = np.random.default_rng(SEED)
    flood(stack, bases, topics, rng, WARM_UP)
    before = {name: rss(pid) for name, pid in pids.items()}
    flood(stack, bases, topics, rng, MUTANTS)
    future = copy.deepcopy(bases[TopicName.SCAN_FRONT])
    future.header.stamp = time_msg(1e9)
    for topic in (TopicName.SCAN_FRONT, TopicName.SCAN_REAR):
        for _ in range(10):
            stack.bus.publisher(topic).publish(future)
    time.sleep(2.0)
    assert {name: stack.pid(name) for name in SERVICE_PROCESSES} == pids  # nobody died
    growth = {name: rss(pid) - before[name] for name, pid in pids.items()}
    assert all(g < RSS_GROWTH for g in growth.values()), growth
    assert StackClient(stack.bus).try_integrated(1e8, 1.0) is not None  # the future stamps opened no barrier
    assert_maps_sane(stack)
    answer_right(stack)
    assert_maps_sane(stack)
    print("RSS growth (MB) under the warm-up:", {n: round((before[n] - start[n]) / 2**20, 1) for n in pids},
          f"and under the {MUTANTS} mutants per key after it:", {n: round(g / 2**20, 1) for n, g in growth.items()})


def flood(s: Stack, bases: dict[str, object], topics: list[str], rng: np.random.Generator, n: int) -> None:
    """`n` mutants of each topic's real sample on its key: 70% well-formed and hostile, the rest damaged."""
    for topic in topics:
        spec = registry.topic(topic)
        pub = s.bus.publisher(topic)
        valid = encode(bases[topic], spec.type)
        for i in range(n):
            # the clock is the simulation's own time, trusted from the robot role (docs/faults.md): it only
            # gets payloads that do not decode
            hostile = topic != TopicName.CLOCK and rng.random() < 0.7
            pub.publish_raw(mutator.well_formed(rng, bases[topic], spec.type) if hostile
                            else mutator.damaged(rng, valid)[: len(valid) - 1 if topic == TopicName.CLOCK else None])
            if i % 25 == 0:
                time.sleep(0.05)  # let the subscribers keep up rather than the transport drop the rest


def test_a_mapping_restarted_away_from_the_dock_finds_the_robot_again(stack) -> None:
    """Killed once the robot is a metre from its dock, mapping comes back, is told nothing, and places the
    robot where it is (within 5 cm) from its first scans: it re-anchors on the layout instead of at the dock."""
    dock = np.array([SCENE.dock.x, SCENE.dock.y])
    away = threading.Event()
    truth: list[np.ndarray] = []

    def on_truth(sample) -> None:
        p = sample.msg.robot_pose.position
        truth.append(np.array([p.x, p.y]))
        if np.linalg.norm(truth[-1] - dock) > 1.0:
            away.set()

    sub = stack.bus.subscribe(TopicName.SIM_TRUTH, on_truth)
    pid = stack.pid("mapping")
    stack.reset()
    asker = stack.asker(LONG_QUESTION)
    try:
        assert away.wait(120), "the robot never left its dock"
        os.kill(pid, signal.SIGKILL)
        _, err = asker.communicate(timeout=60)
        assert asker.returncode != 0 and "mapping" in err, err
    finally:
        sub.close()
        asker.kill()
    stack.wait_all_up()
    poses = PoseTracker()
    subs = [stack.bus.subscribe(TopicName.ODOM, lambda s: poses.on_odom(s.msg)),
            stack.bus.subscribe(TopicName.TF, lambda s: poses.on_tf(s.msg))]
    try:
        p = truth_after_step(stack, 0.5).robot_pose.position
        where = np.array([p.x, p.y])
        seen = poses.latest()
    finally:
        for s in subs:
            s.close()
    assert seen is not None and np.linalg.norm(seen[:2, 3] - where) < 0.05, (seen[:2, 3], where)
    assert "re-anchored at" in (stack.run_dir / "mapping.log").read_text()
    answer_right(stack)


def truth_after_step(s: Stack, duration: float = 0.2) -> object:
    """The simulator's last sim/truth after a short step (the step also gives mapping scans)."""
    got: queue.Queue = queue.Queue()
    sub = s.bus.subscribe(TopicName.SIM_TRUTH, got.put)
    try:
        s.bus.call(ServiceName.SIM_STEP, new(f"{registry.STEP_SIM}_Request", duration=duration), 30)
        time.sleep(1.0)  # what the step published, mapping's odometry included, reaches this process
        last = got.get(timeout=10)
        while not got.empty():
            last = got.get()
        return last.msg
    finally:
        sub.close()
