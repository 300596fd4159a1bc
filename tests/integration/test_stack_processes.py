"""The real stack under the process manager, watched from separate client processes."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from bus.liveliness import TokenWatch
from bus.session import Bus
from bus.settings import BusSettings
from iqa.launch import load_stack
from support.endpoints import free_endpoint
from support.stack import IQA, ROOT, iqa, running_stack, status

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def stack(tmp_path_factory) -> Iterator[tuple[str, Path]]:
    """The whole stack, up under supervisord on a private loopback port."""
    with running_stack(free_endpoint(), tmp_path_factory.mktemp("stack")) as s:
        yield s


def test_every_service_is_up_with_its_token(stack) -> None:
    rows = status(*stack)
    for name in load_stack().processes:
        assert rows[name]["state"] == "RUNNING"
    assert all(rows[n]["token"] for n in load_stack().services)


@pytest.mark.skipif(shutil.which("ss") is None, reason="needs ss (iproute2)")
def test_with_plain_defaults_the_stack_listens_once_on_loopback(stack) -> None:
    pids = {row["pid"] for row in status(*stack).values()}
    sockets = subprocess.run(["ss", "-ltnupH"], capture_output=True, text=True, check=True).stdout.splitlines()
    ours = [line.split()[4] for line in sockets if any(f"pid={pid}," in line for pid in pids)]
    assert ours == [stack[0].removeprefix("tcp/")]  # the router's one listener; services only dial out


def test_separate_client_receives_each_sensor_stream_decoded(stack) -> None:
    endpoint, _ = stack
    out = subprocess.run([sys.executable, str(ROOT / "tests" / "support" / "stack_client.py"), endpoint, "20"],
                         capture_output=True, text=True, timeout=60, cwd=ROOT, check=False)
    report = json.loads(out.stdout)
    assert report["pid"] != os.getpid()
    assert report["received"] == report["expected"]


def test_topics_lists_live_streams_with_types(stack) -> None:
    out = iqa("topics", "--endpoint", stack[0], "--json")
    rows = {(r["kind"], r["name"]): r["type"] for r in json.loads(out.stdout)}
    assert rows[("topic", "/robot0/scan_front")] == "sensor_msgs/msg/LaserScan"
    assert rows[("service", "/robot0/base/follow_path")] == "iqa_msgs/srv/FollowPath"


def test_echo_prints_a_decoded_scan(stack) -> None:
    out = iqa("echo", "scan_front", "--endpoint", stack[0])
    assert out.returncode == 0, out.stderr
    msg = json.loads(out.stdout.splitlines()[0])
    assert msg["ranges"]["len"] == 1440 and msg["header"]["frame_id"] == "laser_front_link"
    bad = iqa("echo", "no_such_topic", "--endpoint", stack[0])
    assert bad.returncode != 0 and "unknown topic" in bad.stderr


def test_nodes_and_topic_info_show_the_graph_as_ros2_would(stack) -> None:
    out = iqa("nodes", "--endpoint", stack[0], "--json")
    assert out.returncode == 0, out.stderr
    found = {n["name"]: n for n in json.loads(out.stdout)}
    assert {f"/robot0/{s}" for s in load_stack().services} <= set(found)
    assert "/robot0/iqa_nodes" not in found  # the asking client itself is left out
    assert "/robot0/scan_front" in found["/robot0/sim_bridge"]["publishes"]
    assert "/robot0/qa/ask" in found["/robot0/planner"]["serves"]
    info = json.loads(iqa("topics", "info", "scan_front", "--endpoint", stack[0], "--json").stdout)
    assert info["type"] == "sensor_msgs/msg/LaserScan" and info["publishers"] == ["/robot0/sim_bridge"]
    assert "/robot0/mapping" in info["subscribers"] and info["qos"]["reliability"] == "best_effort"


def test_topics_hz_gives_the_configured_laser_rate_by_stamp(stack) -> None:
    from services.sim_bridge.settings import SimBridgeSettings

    out = iqa("topics", "hz", "scan_front", "--endpoint", stack[0], "--window", "3", "--json")
    assert out.returncode == 0, out.stderr
    rate = json.loads(out.stdout)
    assert rate["samples"] >= 3
    assert rate["stamp_hz"] == pytest.approx(SimBridgeSettings().laser.rate_hz, rel=0.01)
    assert rate["wall_hz"] > 0  # the wall rate is what this machine keeps up with: reported, not asserted


def test_a_service_called_from_yaml_answers_and_a_bad_request_is_named(stack) -> None:
    out = iqa("service", "call", "mapping/get_places", "{decay_lambda: 0.5}", "--endpoint", stack[0])
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["success"] is True
    bad = iqa("service", "call", "map/get", "{knd: semantic}", "--endpoint", stack[0])
    assert bad.returncode == 2 and "unknown field 'knd'" in bad.stderr
    assert "unknown service" in iqa("service", "call", "no/such", "--endpoint", stack[0]).stderr


def test_one_service_restarts_and_its_log_shows_it(stack) -> None:
    endpoint, run_dir = stack
    before = status(endpoint, run_dir)["planner"]["pid"]
    out = iqa("restart", "planner", "--endpoint", endpoint, "--run-dir", str(run_dir))
    assert out.returncode == 0, out.stderr
    after = status(endpoint, run_dir)["planner"]
    assert after["pid"] != before and after["state"] == "RUNNING" and after["token"]
    log = iqa("logs", "planner", "--endpoint", endpoint, "--run-dir", str(run_dir), "-n", "3")
    assert log.returncode == 0 and "planner is up" in log.stdout
    assert "unknown process" in iqa("logs", "nobody", "--run-dir", str(run_dir)).stderr


def test_killed_sim_bridge_comes_back(stack) -> None:
    endpoint, run_dir = stack
    before = status(endpoint, run_dir)["sim_bridge"]["pid"]
    with Bus(BusSettings(endpoint=endpoint), "test_watch") as bus:
        watch = TokenWatch(bus, ["sim_bridge"])
        assert not watch.wait_all(30)
        os.kill(before, signal.SIGKILL)
        with watch.changed:  # the token goes away when the process dies ...
            assert watch.changed.wait_for(lambda: "sim_bridge" not in watch.alive, timeout=30)
        assert not watch.wait_all(60)  # ... and comes back when supervisord restarts it
        watch.close()
    after = status(endpoint, run_dir)["sim_bridge"]
    assert after["pid"] != before and after["state"] == "RUNNING"


def test_record_survives_garbage_and_rerun_verifies(stack, tmp_path) -> None:
    endpoint, _ = stack
    rrd = tmp_path / "run.rrd"
    proc = subprocess.Popen([*IQA, "record", str(rrd), "--endpoint", endpoint, "--duration", "4"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    with Bus(BusSettings(endpoint=endpoint), "test_garbage") as bus:
        rng = np.random.default_rng(0)
        pubs = [bus.publisher(t) for t in ("scan_front", "camera/color/image_raw", "sim/truth", "tf")]
        for i in range(200):
            pubs[i % len(pubs)].publish_raw(rng.bytes(int(rng.integers(0, 300))))
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "scan_front" in out and "camera/color/image_raw" in out
    verify = subprocess.run([str(Path(sys.executable).parent / "rerun"), "rrd", "verify", str(rrd)],
                            capture_output=True, text=True, timeout=60, check=False)
    assert verify.returncode == 0, verify.stdout + verify.stderr
    rows = status(*stack)
    assert all(r["state"] == "RUNNING" for r in rows.values())


def hostile_requests() -> dict[str, object]:
    """One well-formed request with hostile values for each service of the registry."""
    from bus.paths import path_msg
    from bus.rosmsg import time_msg
    from schemas import registry
    from schemas.types import new
    from world.robot import ARM_JOINTS

    nan = float("nan")
    point = new(registry.JOINT_TRAJECTORY_POINT, positions=np.full(len(ARM_JOINTS), nan), velocities=np.zeros(0),
                accelerations=np.zeros(0), effort=np.zeros(0),
                time_from_start=new("builtin_interfaces/msg/Duration", sec=1, nanosec=0))
    trajectory = new(registry.JOINT_TRAJECTORY, header=new("std_msgs/msg/Header", stamp=time_msg(0.0), frame_id=""),
                     joint_names=list(ARM_JOINTS), points=[point])
    dock = new("geometry_msgs/msg/Pose", position=new("geometry_msgs/msg/Point", x=nan, y=0.0, z=0.0),
               orientation=new("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=0.0, w=1.0))
    return {
        "sim/reset": new(f"{registry.RESET_SIM}_Request", scene_yaml="x" * 2_000_000, arrangement_json=""),
        "sim/step": new(f"{registry.STEP_SIM}_Request", duration=nan),
        "base/follow_path": new(f"{registry.FOLLOW_PATH}_Request", path=path_msg([(nan, 1e308, 0.0)]),
                                max_linear_speed=0.3, max_angular_speed=1.0),
        "arm/follow_joint_trajectory": new(f"{registry.FOLLOW_JOINT_TRAJECTORY}_Request", trajectory=trajectory,
                                           goal_tolerance=0.01),
        "gripper/command": new(f"{registry.SET_GRIPPER}_Request", opening=float("inf")),
        "gripper/door_grasp": new(f"{registry.DOOR_GRASP}_Request", container="x" * 1_000_000, grasp=True),
        "map/get": new(f"{registry.GET_MAP}_Request", kind="memorial", decay_lambda=nan),
        "mapping/begin_task": new(f"{registry.BEGIN_TASK}_Request", home="", task_id="hostile", dock_pose=dock),
        "mapping/finish_task": new(f"{registry.FINISH_TASK}_Request", meta_json="{" + " " * 10_000_000 + "}"),
        "mapping/get_places": new(f"{registry.GET_PLACES}_Request", decay_lambda=float("inf")),
        "mapping/wait_integrated": new(f"{registry.WAIT_INTEGRATED}_Request", stamp=time_msg(1e9), timeout=nan),
        "qa/ask": new(f"{registry.ASK_QUESTION}_Request", question="Is there " + "a" * 1_000_000, task_id=""),
        "manipulation/primitive": new(f"{registry.ARM_PRIMITIVE}_Request", primitive="open", container="fridge",
                                      max_angle=nan),
    }


def test_every_service_answers_hostile_requests_with_a_clear_error_and_then_serves(stack) -> None:
    from bus.client import StackClient
    from bus.session import ServiceFailed
    from schemas import registry

    requests = hostile_requests()
    assert set(requests) == set(registry.SERVICES)
    with Bus(BusSettings(endpoint=stack[0]), "test_hostile") as bus:
        for name, request in requests.items():
            try:
                reply = bus.call(name, request, timeout=5.0)  # no reply within 5 s fails the test
            except ServiceFailed as exc:
                assert str(exc).startswith(name) and len(str(exc)) < 2000, name
            else:
                assert not reply.success and "too long" in reply.message, name  # qa/ask refuses in its reply
        assert StackClient(bus).get_map("occupancy").success
