"""Roles in the registry, the access control generated from them, and which endpoints a router may listen on."""

from __future__ import annotations

import pytest

from bus.acl import ALL_MESSAGES, access_control, cache_key, service_key, topic_key
from bus.security import (
    SecurityError,
    exposure_error,
    local_endpoint,
    loopback_endpoint,
    parse_endpoint,
    router_listeners,
)
from schemas import registry
from schemas.registry import Role


def rules_of(role: Role) -> list[dict]:
    acl = access_control(0, "robot0")
    (policy,) = [p for p in acl["policies"] if p["subjects"] == [role.value]]
    return [r for r in acl["rules"] if r["id"] in policy["rules"]]


def keys_for(role: Role, message: str, flow: str) -> set[str]:
    return {k for r in rules_of(role) if message in r["messages"] and flow in r["flows"] for k in r["key_exprs"]}


def test_access_control_denies_by_default_and_names_each_role_by_certificate_and_user() -> None:
    acl = access_control(0, "robot0")
    assert acl["enabled"] and acl["default_permission"] == "deny"
    assert all(r["permission"] == "allow" for r in acl["rules"])
    subjects = {s["id"]: s for s in acl["subjects"]}
    assert subjects["viewer"] == {"id": "viewer", "cert_common_names": ["iqa-viewer"], "usernames": ["viewer"]}
    assert set(subjects) == {r.value for r in Role}


def test_the_robot_may_do_everything_on_every_registry_key_and_nothing_beyond() -> None:
    keys = keys_for(Role.ROBOT, "put", "ingress")
    for topic in registry.TOPICS.values():
        assert {topic_key(topic, 0, "robot0"), cache_key(topic_key(topic, 0, "robot0"))} <= keys
    for service in registry.SERVICES.values():
        assert service_key(service, 0, "robot0") in keys
    assert "**" not in keys and not any(k.startswith("1/") or "/robot1/" in k for k in keys)
    assert all(set(r["messages"]) == set(ALL_MESSAGES) for r in rules_of(Role.ROBOT))


@pytest.mark.parametrize("role", registry.REMOTE_ROLES)
def test_a_remote_role_sends_nothing_into_the_robot(role: Role) -> None:
    for message in ("put", "delete", "reply", "declare_queryable", "liveliness_token"):
        assert keys_for(role, message, "ingress") == set()


def test_a_viewer_reads_maps_status_poses_and_sensors_but_not_the_truth_and_calls_nothing() -> None:
    readable = keys_for(Role.VIEWER, "declare_subscriber", "ingress")
    for name in ("map/occupancy", "map/semantic", "map/memorial", "status", "tf", "odom", "scan_front",
                 "camera/color/image_raw"):
        assert topic_key(registry.topic(name), 0, "robot0") in readable
    for name in ("sim/truth", "sim/scene"):
        assert topic_key(registry.topic(name), 0, "robot0") not in readable
    service_keys = {service_key(s, 0, "robot0") for s in registry.SERVICES.values()}
    assert not service_keys & keys_for(Role.VIEWER, "query", "ingress")


def test_an_operator_asks_questions_only() -> None:
    queried = keys_for(Role.OPERATOR, "query", "ingress")
    service_keys = {s.name: service_key(s, 0, "robot0") for s in registry.SERVICES.values()}
    assert {name for name, key in service_keys.items() if key in queried} == {"qa/ask"}
    assert topic_key(registry.topic("sim/truth"), 0, "robot0") in keys_for(Role.OPERATOR, "put", "egress")


def test_a_registry_entry_must_say_who_may_use_it() -> None:
    with pytest.raises(TypeError):
        registry.Topic("new/topic", registry.STRING, registry.RELIABLE, "no roles")  # type: ignore[call-arg]
    with pytest.raises(ValueError, match="must include robot"):
        registry.Service("new/service", registry.ASK_QUESTION, "only remote", frozenset({Role.VIEWER}))


@pytest.mark.parametrize(("endpoint", "secure", "insecure", "refused"), [
    ("tcp/127.0.0.1:7447", False, False, None),
    ("tcp/localhost:7447", False, False, None),
    ("tcp/[::1]:7447", False, False, None),
    ("tcp/0.0.0.0:7447", False, False, "iqa secure init"),
    ("tcp/10.0.0.5:7447", False, False, "--insecure"),
    ("tcp/robot.example:7447", False, False, "--insecure"),
    ("tcp/0.0.0.0:7447", False, True, None),
    ("tls/0.0.0.0:7447", True, False, None),
    ("tls/0.0.0.0:7447", False, False, "needs --secure"),
    ("tcp/0.0.0.0:7447", True, False, "needs a tls/ endpoint"),
])
def test_which_endpoints_a_router_may_listen_on(endpoint, secure, insecure, refused) -> None:
    why = exposure_error(endpoint, secure, insecure)
    assert why is None if refused is None else refused in why


def test_the_refusal_names_both_ways_out() -> None:
    why = exposure_error("tcp/0.0.0.0:7447", False, False)
    assert "iqa secure init" in why and "--insecure" in why and "--host 0.0.0.0" not in why


def test_endpoints_parse_strictly_and_a_wildcard_is_dialled_on_loopback() -> None:
    assert local_endpoint("tls/0.0.0.0:7447") == "tls/127.0.0.1:7447"
    assert local_endpoint("tcp/[::]:7447") == "tcp/[::1]:7447"
    assert local_endpoint("tls/10.0.0.5:7447") == "tls/10.0.0.5:7447"  # a client elsewhere dials the address


def test_the_stacks_own_processes_dial_their_router_on_loopback_whatever_it_listens_on() -> None:
    assert loopback_endpoint("tls/10.0.0.5:7447") == "tls/127.0.0.1:7447"
    assert loopback_endpoint("tcp/[fd00::5]:7447") == "tcp/[::1]:7447"
    assert loopback_endpoint("tcp/localhost:7447") == "tcp/localhost:7447"
    assert router_listeners("tls/10.0.0.5:7447") == ["tls/10.0.0.5:7447", "tls/127.0.0.1:7447"]
    assert router_listeners("tls/0.0.0.0:7447") == ["tls/0.0.0.0:7447"]
    assert router_listeners("tcp/127.0.0.1:7447") == ["tcp/127.0.0.1:7447"]
    for bad in ("udp/1.2.3.4:1", "tcp/1.2.3.4", "tcp/1.2.3.4:99999", "tcp//x:1", "tcp/a b:1"):
        with pytest.raises(SecurityError):
            parse_endpoint(bad)


def test_granting_a_role_a_topics_writers_or_a_services_servers_opens_exactly_that(monkeypatch) -> None:
    topic = registry.Topic("ui/pointer", registry.POSE_STAMPED, registry.RELIABLE, "a remote pointer",
                           registry.EVERYONE, writers=registry.OPERATORS)
    service = registry.Service("ui/confirm", registry.ASK_QUESTION, "a remote confirmation", registry.STACK_ONLY,
                               servers=registry.OPERATORS)
    monkeypatch.setitem(registry.TOPICS, topic.name, topic)
    monkeypatch.setitem(registry.SERVICES, service.name, service)
    key, served = topic_key(topic, 0, "robot0"), service_key(service, 0, "robot0")
    assert keys_for(Role.OPERATOR, "put", "ingress") == {key}
    assert keys_for(Role.OPERATOR, "declare_queryable", "ingress") == {served}
    assert keys_for(Role.VIEWER, "put", "ingress") == set()
    assert key in keys_for(Role.VIEWER, "put", "egress")  # every role may read it
