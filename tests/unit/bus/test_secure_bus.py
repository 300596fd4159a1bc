"""The secure bus over a real loopback router: mutual TLS, a password per role, and the generated access control.

The router enforces the roles; the checks in `Bus` only make a refusal clear. So every "may not" here is tried
past them, on the raw Zenoh session, and a trusted (robot) client looks for what got through.
"""

from __future__ import annotations

import shutil
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import zenoh

from bus.acl import service_key, topic_key
from bus.router import open_router
from bus.session import Bus, BusError, ServiceFailed
from bus.settings import BusSettings
from iqa.secure import init
from schemas import registry
from schemas.registry import Role
from schemas.types import new
from support.endpoints import free_endpoint
from support.secure_probes import raw_viewer_config

FORGED = b"forged by a remote client"


def reached(_request) -> None:
    """A handler that proves the call reached the server."""
    raise RuntimeError("reached the server")


@dataclass
class SecureBus:
    """A secure router, its credentials, and the robot's process serving and listening on it."""

    endpoint: str
    creds: Path
    robot: Bus
    heard: list[bytes]

    def settings(self, role: Role, **kw) -> BusSettings:
        return BusSettings(endpoint=self.endpoint, secure_dir=self.creds, role=role, connect_timeout_s=1.0, **kw)


@pytest.fixture(scope="module")
def secure(tmp_path_factory) -> Iterator[SecureBus]:
    creds = tmp_path_factory.mktemp("secure") / "creds"
    init(creds, [])
    endpoint = free_endpoint().replace("tcp/", "tls/")
    router = open_router(BusSettings(endpoint=endpoint, secure_dir=creds))
    robot = Bus(BusSettings(endpoint=endpoint, secure_dir=creds), "robot_test")
    heard: list[bytes] = []
    lock = threading.Lock()

    def hear(sample: zenoh.Sample) -> None:
        with lock:
            heard.append(sample.payload.to_bytes())

    for name in ("scan_front", "tf"):
        robot.session.declare_subscriber(topic_key(registry.topic(name), 0, "robot0"), hear)
    for name in ("qa/ask", "sim/reset", "mapping/finish_task"):
        robot.serve(name, reached)
    header = new("std_msgs/msg/Header", stamp=new("builtin_interfaces/msg/Time", sec=1, nanosec=0), frame_id="")
    robot.publisher("status").publish(new(registry.SERVICE_STATE, header=header, service="robot_test",
                                          state="ready", detail="up before anyone watched"))
    robot.declare_alive()
    try:
        yield SecureBus(endpoint, creds, robot, heard)
    finally:
        robot.close()
        router.close()


def raw_get(bus: Bus, key: str, timeout: float = 1.5) -> list[str]:
    """Every reply (ok or error text) to a query on `key`, asked past the Bus's role checks."""
    out = []
    for reply in bus.session.get(key, payload=b"", timeout=timeout, target=zenoh.QueryTarget.ALL_COMPLETE):
        out.append("ok" if reply.ok is not None else reply.err.payload.to_string())
    return [r for r in out if "timeout" not in r.lower()]


def test_viewer_gets_latched_status_late_and_sees_the_stack_alive(secure) -> None:
    got: list[str] = []
    with Bus(secure.settings(Role.VIEWER), "viewer") as viewer:
        viewer.subscribe("status", lambda s: got.append(s.msg.detail))
        deadline = time.monotonic() + 5
        while not got and time.monotonic() < deadline:
            time.sleep(0.05)
        assert got == ["up before anyone watched"]
        assert "robot_test" in viewer.alive_processes()


@pytest.mark.parametrize("service", ["qa/ask", "sim/reset", "mapping/finish_task"])
def test_viewer_calls_get_no_reply_even_past_the_client_check(secure, service: str) -> None:
    with Bus(secure.settings(Role.VIEWER), "viewer") as viewer:
        with pytest.raises(BusError, match="viewer role may not call"):
            viewer.call(service, None)
        assert raw_get(viewer, service_key(registry.service(service), 0, "robot0")) == []


def test_operator_asks_but_cannot_reset_or_finish_a_task(secure) -> None:
    with Bus(secure.settings(Role.OPERATOR), "operator") as op:
        with pytest.raises(ServiceFailed, match="reached the server"):
            op.call("qa/ask", new(f"{registry.ASK_QUESTION}_Request", question="Is there an apple?", task_id=""))
        for service in ("sim/reset", "mapping/finish_task"):
            assert raw_get(op, service_key(registry.service(service), 0, "robot0")) == []


def test_the_robot_role_reaches_every_service(secure) -> None:
    with Bus(secure.settings(Role.ROBOT), "robot_client") as robot:
        assert raw_get(robot, service_key(registry.service("sim/reset"), 0, "robot0")) != []


@pytest.mark.parametrize("role", [Role.VIEWER, Role.OPERATOR])
def test_remote_puts_on_robot_topics_reach_no_trusted_subscriber(secure, role: Role) -> None:
    secure.heard.clear()
    with Bus(secure.settings(role), str(role)) as remote, Bus(secure.settings(Role.ROBOT), "control") as control:
        for name in ("scan_front", "tf"):
            remote.session.put(topic_key(registry.topic(name), 0, "robot0"), FORGED)
        control.session.put(topic_key(registry.topic("tf"), 0, "robot0"), b"control")
        time.sleep(1.0)
    assert secure.heard == [b"control"]  # the trusted listener works, and heard no forgery


def test_a_certificate_with_another_roles_user_and_password_gets_nothing(secure, tmp_path) -> None:
    # the viewer's certificate with the operator's name and password: both are valid, but no subject has both
    mixed = tmp_path / "mixed"
    shutil.copytree(secure.creds / "viewer", mixed / "operator")
    shutil.copy(secure.creds / "operator" / "password", mixed / "operator" / "password")
    got: list[str] = []
    with Bus(BusSettings(endpoint=secure.endpoint, secure_dir=mixed, role=Role.OPERATOR), "mixed") as bus:
        bus.subscribe("status", lambda s: got.append(s.msg.detail))
        time.sleep(1.5)
        assert got == [] and bus.alive_processes(timeout=1.0) == set()


def _refused(settings: BusSettings) -> str:
    with pytest.raises(BusError) as err:
        Bus(settings, "refused")
    return str(err.value)


def test_a_wrong_password_is_refused(secure, tmp_path) -> None:
    wrong = tmp_path / "wrong"
    shutil.copytree(secure.creds / "viewer", wrong / "viewer")
    (wrong / "viewer" / "password").write_text("not-the-password\n")
    assert "cannot join the bus" in _refused(BusSettings(endpoint=secure.endpoint, secure_dir=wrong,
                                                         role=Role.VIEWER, connect_timeout_s=1.0))


def test_plain_tcp_to_the_tls_port_is_refused(secure) -> None:
    plain = BusSettings(endpoint=secure.endpoint.replace("tls/", "tcp/"), connect_timeout_s=1.0)
    assert "cannot join the bus" in _refused(plain)


@pytest.mark.parametrize("with_password", [True, False])
def test_tls_without_a_client_certificate_is_refused(secure, with_password: bool) -> None:
    password = (secure.creds / "viewer" / "password").read_text().strip() if with_password else None
    with pytest.raises(zenoh.ZError):
        zenoh.open(raw_viewer_config(secure.endpoint, secure.creds, cert=False, password=password))


def test_a_secret_readable_by_others_is_refused_before_connecting(secure, tmp_path) -> None:
    loose = tmp_path / "loose"
    shutil.copytree(secure.creds / "viewer", loose / "viewer")
    (loose / "viewer" / "key.pem").chmod(0o644)
    assert "chmod 600" in _refused(BusSettings(endpoint=secure.endpoint, secure_dir=loose, role=Role.VIEWER))


def test_remote_roles_cannot_publish_serve_or_declare_tokens_through_the_bus(secure) -> None:
    with Bus(secure.settings(Role.VIEWER), "viewer") as viewer:
        for attempt in (lambda: viewer.publisher("tf"), lambda: viewer.serve("qa/ask", reached),
                        viewer.declare_alive, lambda: viewer.subscribe("sim/truth", print)):
            with pytest.raises(BusError, match="viewer role may not"):
                attempt()
