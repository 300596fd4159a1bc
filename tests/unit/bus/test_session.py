"""The bus layer over a real loopback router: pub/sub, garbage, services, liveliness, late joiners."""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable

import numpy as np
import pytest

from bus.session import Bus, ServiceFailed, ServiceUnavailable
from schemas import registry
from schemas.types import new


def string_msg(text: str):
    return new(registry.STRING, data=text)


def eventually(check: Callable[[], bool], timeout: float = 5.0) -> bool:
    """Whether `check` holds within `timeout` seconds (liveliness news takes a moment between sessions)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if check():
            return True
        time.sleep(0.05)
    return check()


def wait_for(q: queue.Queue, timeout: float = 5.0):
    return q.get(timeout=timeout)


def test_publish_subscribe_with_attachment(bus_settings) -> None:
    got: queue.Queue = queue.Queue()
    with Bus(bus_settings, "a") as a, Bus(bus_settings, "b") as b:
        b.subscribe("clock", got.put)
        pub = a.publisher("clock")
        clock = new(registry.CLOCK, clock=new("builtin_interfaces/msg/Time", sec=3, nanosec=5))
        for _ in range(50):  # the subscription needs a moment to reach the router
            pub.publish(clock)
            try:
                sample = got.get(timeout=0.1)
                break
            except queue.Empty:
                continue
        assert sample.msg.clock.sec == 3
        assert sample.attachment is not None and len(sample.attachment.source_gid) == 16
        assert sample.key.startswith("0/robot0/clock/rosgraph_msgs::msg::dds_::Clock_/RIHS01_")


def test_garbage_payload_is_dropped_and_subscriber_lives(bus_settings) -> None:
    got: queue.Queue = queue.Queue()
    with Bus(bus_settings, "a") as a, Bus(bus_settings, "b") as b:
        sub = b.subscribe("sim/truth", got.put)
        pub = a.publisher("sim/truth")
        good = new(registry.SIM_TRUTH, header=new("std_msgs/msg/Header", stamp=new(
            "builtin_interfaces/msg/Time", sec=1, nanosec=0), frame_id="map"), scene_name="k",
            arrangement_seed=1, robot_pose=new("geometry_msgs/msg/Pose", position=new(
                "geometry_msgs/msg/Point", x=0.0, y=0.0, z=0.0), orientation=new(
                "geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=0.0, w=1.0)),
            objects=[], door_names=[], door_angles=np.zeros(0))
        pub.publish(good)
        wait_for(got)
        for seed in range(20):
            pub.publish_raw(np.random.default_rng(seed).bytes(37))
        pub.publish(good)
        assert wait_for(got).msg.scene_name == "k"
        assert sub.dropped >= 19


def test_service_call_reply_error_and_unavailable(bus_settings) -> None:
    with Bus(bus_settings, "srv") as server, Bus(bus_settings, "cli") as client:
        def handler(req):
            if req.duration < 0:
                raise ValueError("duration must be >= 0")
            return new(f"{registry.STEP_SIM}_Response", success=True, message="ok",
                       end_time=new("builtin_interfaces/msg/Time", sec=int(req.duration), nanosec=0))

        server.serve("sim/step", handler)
        # the router learns of the queryable a moment later (the stack waits on liveliness tokens for this)
        assert eventually(lambda: ("SS", "/robot0/sim/step") in {(e.kind, e.name) for e in client.graph(0.5)})
        resp = client.call("sim/step", new(f"{registry.STEP_SIM}_Request", duration=2.0))
        assert resp.success and resp.end_time.sec == 2
        with pytest.raises(ServiceFailed, match="duration must be"):
            client.call("sim/step", new(f"{registry.STEP_SIM}_Request", duration=-1.0))
        with pytest.raises(ServiceUnavailable):
            client.call("sim/reset", new(f"{registry.RESET_SIM}_Request", scene_yaml="",
                                         arrangement_json=""), timeout=1.0)


def test_liveliness_tokens(bus_settings) -> None:
    with Bus(bus_settings, "watcher") as watcher:
        svc = Bus(bus_settings, "mapping")
        svc.declare_alive()
        assert eventually(lambda: "mapping" in watcher.alive_processes())
        svc.close()
        assert eventually(lambda: "mapping" not in watcher.alive_processes())


def test_late_subscriber_gets_latched_sample(bus_settings) -> None:
    got: queue.Queue = queue.Queue()
    with Bus(bus_settings, "pub") as a:
        pub = a.publisher("robot_description")
        pub.publish(string_msg("<robot/>"))
        done = threading.Event()
        with Bus(bus_settings, "late") as b:
            b.subscribe("robot_description", got.put)
            assert wait_for(got).msg.data == "<robot/>"
            done.set()


def test_graph_tokens_list_topics_and_services(bus_settings) -> None:
    from schemas.graph import ros_type_name

    with Bus(bus_settings, "sim_bridge") as a, Bus(bus_settings, "watcher") as w:
        a.publisher("scan_front")
        a.serve("sim/step", lambda req: None)
        wanted = {"MP": "/robot0/scan_front", "SS": "/robot0/sim/step"}
        assert eventually(lambda: wanted.items() <= {(e.kind, e.name) for e in w.graph()})
        entries = w.graph()
        pubs = {(e.name, ros_type_name(e.dds_type)) for e in entries if e.kind == "MP"}
        assert ("/robot0/scan_front", registry.LASER_SCAN) in pubs
        assert any(e.kind == "SS" and e.name == "/robot0/sim/step" for e in entries)
        assert any(e.kind == "NN" and e.node == "sim_bridge" for e in entries)


def test_graph_token_format_matches_rmw_zenoh_example() -> None:
    from schemas.graph import GraphEntity

    token = GraphEntity(2, "f9980ee0495eaafb3e38f0d19e2eae12", 0, 10, "NN", "", "add_two_ints_server").token()
    assert token == "@ros2_lv/2/f9980ee0495eaafb3e38f0d19e2eae12/0/10/NN/%/%/add_two_ints_server"


def test_a_state_published_many_times_leaves_one_publisher_and_a_late_subscriber_gets_the_last(bus_settings) -> None:
    from bus.node import publish_state

    got: queue.Queue = queue.Queue()
    passed: queue.Queue = queue.Queue()
    with Bus(bus_settings, "often") as a, Bus(bus_settings, "late") as b, Bus(bus_settings, "witness") as w:
        w.subscribe("status", lambda s: passed.put(s.msg.detail))
        publish_state(a, "busy", "warm-up")
        assert wait_for(passed) == "warm-up"  # the witness is connected to the publisher
        for k in range(50):
            publish_state(a, "busy", f"state {k}")
        assert a.publisher("status") is a.publisher("status")
        while wait_for(passed) != "state 49":  # every put has gone through the router: none is in flight
            pass
        b.subscribe("status", lambda s: got.put(s.msg.detail))
        assert wait_for(got) == "state 49"
        time.sleep(0.5)
        assert got.empty()


def test_a_message_larger_than_the_bound_is_not_delivered(bus_settings) -> None:
    from bus.session import MAX_MESSAGE_BYTES

    got: queue.Queue = queue.Queue()
    with Bus(bus_settings, "a") as a, Bus(bus_settings, "b") as b:
        b.subscribe("robot_description", lambda s: got.put(len(s.msg.data)))
        pub = a.publisher("robot_description")
        time.sleep(0.3)
        pub.publish(string_msg("x" * (MAX_MESSAGE_BYTES + 1024)))
        pub.publish(string_msg("y" * 1000))
        assert wait_for(got) == 1000
        assert got.empty()


def test_the_router_drops_under_congestion_only_towards_interfaces_beyond_the_stacks_own() -> None:
    import socket

    from bus.session import remote_drop_rules
    from bus.settings import BusSettings

    names = {name for _, name in socket.if_nameindex()}
    rules = remote_drop_rules(BusSettings())
    if names - {"lo"}:
        (rule,) = rules
        assert set(rule["interfaces"]) == names - {"lo"} and rule["flows"] == ["egress"]
        assert rule["overwrite"] == {"congestion_control": "drop"} and "put" in rule["messages"]
    assert remote_drop_rules(BusSettings(lossless_interfaces=tuple(names))) == []  # nothing beyond: no rule


def test_a_process_name_that_is_no_ros_node_name_is_refused(bus_settings) -> None:
    with pytest.raises(ValueError, match="invalid ROS node name 'iqa-status'"):
        Bus(bus_settings, "iqa-status")


def test_gids_are_derived_from_the_liveliness_key_as_rmw_zenoh_derives_them() -> None:
    from schemas.graph import entity_gid

    # XXH3-128 of the empty string is 0x99aa06d3014798d8_6001c324468d497f: low 64 bits first, each little-endian
    assert entity_gid("") == bytes.fromhex("7f498d4624c30160" "d8984701d306aa99")
    assert entity_gid("@ros2_lv/0/a/0/1/MP/%/%/n/x") != entity_gid("@ros2_lv/0/a/0/2/MP/%/%/n/x")


def test_a_sample_carries_its_publisher_s_gid_and_a_call_announces_one_client(bus_settings) -> None:
    from bus.rosmsg import time_msg
    from schemas.graph import entity_gid
    from schemas.types import from_plain

    got: queue.Queue = queue.Queue()
    with Bus(bus_settings, "pub") as a, Bus(bus_settings, "sub") as b:
        b.subscribe("scan_front", got.put)
        pub = a.publisher("scan_front")
        keys = [str(r.ok.key_expr) for r in a.session.liveliness().get("@ros2_lv/**", timeout=2.0)
                if r.ok is not None and "/MP/" in str(r.ok.key_expr) and "/pub/" in str(r.ok.key_expr)]
        assert {entity_gid(k) for k in keys} == {pub.gid}
        assert eventually(lambda: (pub.publish(from_plain(registry.LASER_SCAN, {})), not got.empty())[1])
        assert got.get().attachment.source_gid == pub.gid
        a.serve("sim/step", lambda req: new(f"{registry.STEP_SIM}_Response", success=True, message="",
                                                    end_time=time_msg(0.0)))
        for _ in range(2):
            b.call("sim/step", new(f"{registry.STEP_SIM}_Request", duration=0.1))
        clients = [e for e in b.graph() if e.kind == "SC" and e.node == "sub"]
        assert [c.name for c in clients] == ["/robot0/sim/step"]  # one client, however many calls
