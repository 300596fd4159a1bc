"""Clients for the two-host secure tests, run inside a network namespace: `python -m support.secure_probes CMD ...`.

Each prints one JSON line. They go past the `Bus` role checks (raw Zenoh puts and queries), so that what they
show is what the router lets through.
"""

from __future__ import annotations

import json
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import zenoh

from bus.acl import service_key, topic_key
from bus.client import StackClient
from bus.rosmsg import to_seconds
from bus.session import Bus, BusError
from bus.settings import BusSettings
from schemas import registry
from schemas.registry import Role
from schemas.types import new
from support.episodes import fixed_arrangement
from world.arrangement import arrangement_to_dict
from world.scene import DEFAULT_SCENE, load_scene

FORGED = b"forged by a remote client"
FORGED_TOPICS = ("scan_front", "tf")


def settings(endpoint: str, creds: str, role: str, **kw) -> BusSettings:
    """A client's settings with one role's credentials."""
    return BusSettings(endpoint=endpoint, secure_dir=Path(creds), role=Role(role), **kw)


def raw_viewer_config(endpoint: str, creds: Path, cert: bool, password: str | None) -> zenoh.Config:
    """A Zenoh client config built by hand from the viewer's files: with or without its certificate and a
    password (the ways in that the router must refuse)."""
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"client"')
    cfg.insert_json5("connect/endpoints", json.dumps([endpoint]))
    cfg.insert_json5("connect/timeout_ms", "2000")
    cfg.insert_json5("scouting/multicast/enabled", "false")
    if endpoint.startswith("tls/"):
        tls: dict = {"root_ca_certificate": str(creds / "viewer" / "ca.pem")}
        if cert:
            tls |= {"enable_mtls": True, "connect_certificate": str(creds / "viewer" / "cert.pem"),
                    "connect_private_key": str(creds / "viewer" / "key.pem")}
        cfg.insert_json5("transport/link/tls", json.dumps(tls))
    if password is not None:
        cfg.insert_json5("transport/auth/usrpwd", json.dumps({"user": "viewer", "password": password}))
    return cfg


def refusals(endpoint: str, creds: str) -> dict[str, str]:
    """Try to join with no credentials, a wrong password, plain TCP, and TLS without a client certificate."""
    root = Path(creds)
    password = (root / "viewer" / "password").read_text().strip()
    plain = endpoint.replace("tls/", "tcp/")
    cases = {
        "no_credentials": (endpoint, False, None),
        "wrong_password": (endpoint, True, "not-" + password[::-1]),
        "plain_tcp": (plain, False, None),
        "no_client_certificate": (endpoint, False, password),
    }

    def attempt(case: tuple) -> str:
        try:
            session = zenoh.open(raw_viewer_config(case[0], root, case[1], case[2]))
        except zenoh.ZError:
            return "refused"
        session.close()
        return "joined"

    with ThreadPoolExecutor(len(cases)) as pool:
        return dict(zip(cases, pool.map(attempt, cases.values()), strict=True))


def forge(endpoint: str, creds: str, role: str) -> dict[str, int]:
    """Put forged payloads on robot topics, past the client's role check."""
    with Bus(settings(endpoint, creds, role), "forger") as bus:
        for _ in range(5):
            for name in FORGED_TOPICS:
                bus.session.put(topic_key(registry.topic(name), 0, "robot0"), FORGED)
            time.sleep(0.2)
    return {"sent": 5 * len(FORGED_TOPICS)}


def listen(endpoint: str, creds: str) -> dict[str, int]:
    """As the robot, count forged payloads on the forged topics: prints `listening`, then counts until a line
    arrives on stdin."""
    counts = {"forged": 0, "total": 0}
    lock = threading.Lock()

    def hear(sample: zenoh.Sample) -> None:
        with lock:
            counts["total"] += 1
            counts["forged"] += sample.payload.to_bytes() == FORGED

    with Bus(settings(endpoint, creds, "robot"), "trusted_listener") as bus:
        for name in FORGED_TOPICS:
            bus.session.declare_subscriber(topic_key(registry.topic(name), 0, "robot0"), hear)
        print("listening", flush=True)
        sys.stdin.readline()
        time.sleep(0.5)  # samples in flight
    return counts


def calls(endpoint: str, creds: str, role: str, *services: str) -> dict[str, list[str]]:
    """Query services past the client's role check: the replies each got (ok or error text)."""
    out: dict[str, list[str]] = {}
    with Bus(settings(endpoint, creds, role), "caller") as bus:
        for name in services:
            replies = bus.session.get(service_key(registry.service(name), 0, "robot0"), payload=b"", timeout=3.0,
                                      target=zenoh.QueryTarget.ALL_COMPLETE)
            got = ["ok" if r.ok is not None else r.err.payload.to_string() for r in replies]
            out[name] = [g for g in got if "timeout" not in g.lower()]
    return out


def prepare(endpoint: str, creds: str) -> dict[str, float]:
    """As the robot: the fixed arrangement, one second of lockstep, everything mapped."""
    scene = load_scene(DEFAULT_SCENE)
    with Bus(settings(endpoint, creds, "robot"), "preparer") as bus:
        client = StackClient(bus)
        client.reset(arrangement=arrangement_to_dict(fixed_arrangement(scene)))
        r = bus.call("sim/step", new(registry.STEP_SIM + "_Request", duration=1.0), 60)
        client.wait_integrated(to_seconds(r.end_time))
        return {"sim_time": to_seconds(r.end_time)}


COMMANDS = {"refusals": refusals, "forge": forge, "listen": listen, "calls": calls, "prepare": prepare}

if __name__ == "__main__":
    try:
        print(json.dumps(COMMANDS[sys.argv[1]](*sys.argv[2:])), flush=True)
    except BusError as exc:
        print(json.dumps({"error": str(exc)}), flush=True)
        sys.exit(1)
