"""The bus: a Zenoh session with publishers, subscribers and services by registry name.

Keys and attachments follow rmw_zenoh, payloads are CDR, so a ROS 2 node on rmw_zenoh can
talk to any of our streams. A payload that does not decode is logged and dropped.
"""

from __future__ import annotations

import itertools
import json
import logging
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import zenoh

from bus import security
from bus.credentials import CredentialsError
from bus.settings import BusSettings
from schemas import graph, registry
from schemas.keys import Attachment, check_node_name, entity_key, qualify
from schemas.types import decode, encode

log = logging.getLogger(__name__)

MAX_MESSAGE_BYTES = 16 * 1024 * 1024
LOG_EVERY = 100  # a subscriber logs its first bad sample of a kind and then every hundredth


class BusError(RuntimeError):
    """A bus operation failed (no server, timeout, error reply)."""


class ServiceUnavailable(BusError):
    """No server answered a service call."""


class ServiceFailed(BusError):
    """The server answered a service call with an error."""


class _Unannounced:
    """Stands in for a graph token that a remote role does not declare."""

    def undeclare(self) -> None:
        """Nothing to undeclare."""


def remote_interfaces(settings: BusSettings) -> list[str]:
    """The interfaces of this host (network namespace) other than the stack's lossless ones."""
    return sorted({name for _, name in socket.if_nameindex()} - set(settings.lossless_interfaces))


def remote_drop_rules(settings: BusSettings) -> list[dict[str, Any]]:
    """Router QoS overwrite: samples leaving on a remote interface drop under congestion instead of blocking."""
    remote = remote_interfaces(settings)
    if not remote:
        return []
    return [{"id": "remote_subscribers_drop", "interfaces": remote, "messages": ["put", "delete"],
             "flows": ["egress"], "overwrite": {"congestion_control": "drop"}}]


def session_config(settings: BusSettings, *, router: bool = False) -> zenoh.Config:
    """Zenoh config: client of the router (or the router itself), multicast scouting off; with `secure_dir`,
    mutual TLS and passwords (and for the router, access control). Raises SecurityError or CredentialsError."""
    ep = security.parse_endpoint(settings.endpoint)
    if settings.secure_dir is None and ep.proto == "tls":
        raise security.SecurityError(f"{settings.endpoint}: a tls/ endpoint needs a secure folder (--secure DIR)")
    if settings.secure_dir is not None and ep.proto != "tls":
        raise security.SecurityError(f"{settings.endpoint}: a secure folder needs a tls/ endpoint")
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"router"' if router else '"client"')
    endpoints = security.router_listeners(settings.endpoint) if router else [settings.endpoint]
    cfg.insert_json5("listen/endpoints" if router else "connect/endpoints", json.dumps(endpoints))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("timestamping/enabled", "true")
    cfg.insert_json5("transport/link/tx/lease", str(settings.lease_ms))
    # The largest real message is a camera image (~0.3 MB); a hostile request of 10 MB still gets its error
    # reply, and Zenoh's default would take 1 GiB from anyone.
    cfg.insert_json5("transport/link/rx/max_message_size", str(MAX_MESSAGE_BYTES))
    if router and (rules := remote_drop_rules(settings)):
        cfg.insert_json5("qos/network", json.dumps(rules))
    if not router:
        # Wait for the router at start instead of failing when it is a moment late.
        cfg.insert_json5("connect/timeout_ms", str(int(settings.connect_timeout_s * 1000)))
        cfg.insert_json5("connect/exit_on_failure", "true")
    if settings.secure_dir is not None:
        sections = (security.router_security(settings.secure_dir, settings.domain, settings.robot) if router
                    else security.client_security(settings.secure_dir, settings.role))
        security.apply(cfg, sections)
    return cfg


def open_session(settings: BusSettings) -> zenoh.Session:
    """Open a client session; a bad setting or an unreachable/refusing router is a BusError saying which."""
    try:
        cfg = session_config(settings)
    except (security.SecurityError, CredentialsError) as exc:
        raise BusError(str(exc)) from None
    try:
        return zenoh.open(cfg)
    except zenoh.ZError:
        how = (f"as {settings.role.value} over mutual TLS (check the CA, the role's certificate and password)"
               if settings.secure_dir else "(is the stack up? a secure router refuses plain tcp)")
        raise BusError(f"cannot join the bus at {settings.endpoint} {how}") from None


@dataclass
class ReceivedSample:
    """A decoded sample with its rmw_zenoh attachment (None if absent or malformed)."""

    msg: Any
    key: str
    attachment: Attachment | None


class Publisher:
    """Publishes messages of one registry topic, with rmw_zenoh attachments."""

    def __init__(self, bus: Bus, topic: registry.Topic, lossless: bool = False) -> None:
        self.topic = topic
        self.key = bus.key(topic.name, topic.type)
        entity = bus.graph_entity("MP", topic.name, topic.type, topic.qos)
        self.gid = graph.entity_gid(entity.token())  # as rmw_zenoh derives it: ROS 2 tools see the same GID
        self._seq = itertools.count(1)
        self._token = bus.announce(entity)
        qos = topic.qos
        drop = qos.drops_under_congestion and not lossless
        self.blocks = not drop  # under congestion its samples wait rather than drop
        congestion = zenoh.CongestionControl.DROP if drop else zenoh.CongestionControl.BLOCK
        if qos.durability is registry.Durability.TRANSIENT_LOCAL:
            self._pub: Any = zenoh.ext.declare_advanced_publisher(
                bus.session,
                self.key,
                congestion_control=congestion,
                cache=zenoh.ext.CacheConfig(max_samples=qos.depth),
                publisher_detection=True,
            )
        else:
            self._pub = bus.session.declare_publisher(self.key, congestion_control=congestion, express=drop)

    def publish(self, msg: Any) -> None:
        """Serialize and send one message."""
        self.publish_raw(encode(msg, self.topic.type))

    def publish_raw(self, payload: bytes) -> None:
        """Send an already serialized payload (also used by tests to send garbage)."""
        att = Attachment(next(self._seq), time.time_ns(), self.gid).encode()
        self._pub.put(payload, attachment=att)

    def close(self) -> None:
        """Undeclare the publisher and its graph token."""
        self._token.undeclare()
        self._pub.undeclare()


class Subscriber:
    """Decodes samples of one topic and hands them to a callback; bad samples are counted and dropped."""

    def __init__(self, bus: Bus, topic: registry.Topic, callback: Callable[[ReceivedSample], None]) -> None:
        self.topic = topic
        self.key = bus.key(topic.name, topic.type)
        self.received = 0
        self.dropped = 0
        self.failed = 0  # samples whose callback raised
        self._callback = callback
        self._token = bus.graph_token("MS", topic.name, topic.type, topic.qos)
        if topic.qos.durability is registry.Durability.TRANSIENT_LOCAL:
            history = zenoh.ext.HistoryConfig(detect_late_publishers=True, max_samples=topic.qos.depth)
            self._sub: Any = zenoh.ext.declare_advanced_subscriber(
                bus.session, self.key, self._on_sample, history=history
            )
        else:
            self._sub = bus.session.declare_subscriber(self.key, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        try:
            msg = decode(sample.payload.to_bytes(), self.topic.type)
        except Exception as exc:  # noqa: BLE001 - any decoding failure means a bad payload
            self.dropped += 1
            if self.dropped % LOG_EVERY == 1:  # a flood of garbage must not flood the log too
                log.warning("dropped undecodable sample on %s (%s: %s; %d so far)", self.topic.name,
                            type(exc).__name__, exc, self.dropped)
            return
        self.received += 1
        att = None
        if sample.attachment is not None:
            try:
                att = Attachment.decode(sample.attachment.to_bytes())
            except ValueError as exc:
                log.debug("bad attachment on %s: %s", self.key, exc)
        try:
            self._callback(ReceivedSample(msg, str(sample.key_expr), att))
        except Exception:
            self.failed += 1
            if self.failed % LOG_EVERY == 1:
                log.exception("subscriber callback failed on %s (%d so far)", self.topic.name, self.failed)

    def close(self) -> None:
        """Undeclare the subscriber and its graph token."""
        self._token.undeclare()
        self._sub.undeclare()


class ServiceClient:
    """Calls one registry service: its client graph token (SC), its GID and its requests' sequence numbers."""

    def __init__(self, bus: Bus, service: registry.Service) -> None:
        self.service = service
        self.key = bus.key(service.name, service.type)
        entity = bus.graph_entity("SC", service.name, service.type, None)
        self.gid = graph.entity_gid(entity.token())
        self._seq = itertools.count(1)
        self._token = bus.announce(entity)

    def attachment(self) -> bytes:
        """The next request's attachment: its sequence number, the time and this client's GID."""
        return Attachment(next(self._seq), time.time_ns(), self.gid).encode()

    def close(self) -> None:
        """Undeclare the client's graph token."""
        self._token.undeclare()


class ServiceServer:
    """Serves one registry service: requests are handled one at a time in a worker thread."""

    def __init__(self, bus: Bus, service: registry.Service, handler: Callable[[Any], Any]) -> None:
        self.service = service
        self.key = bus.key(service.name, service.type)
        self._handler = handler
        self._queryable = bus.session.declare_queryable(self.key, complete=True)
        self._token = bus.graph_token("SS", service.name, service.type, None)  # announced once it serves
        self._thread = threading.Thread(target=self._serve, name=f"srv:{service.name}", daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        for query in self._queryable:
            try:
                self._answer(query)
            finally:
                query.drop()  # sends the final reply marker at once

    def _answer(self, query: zenoh.Query) -> None:
        req_type, resp_type = f"{self.service.type}_Request", f"{self.service.type}_Response"
        try:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            request = decode(payload, req_type)
        except Exception as exc:  # noqa: BLE001
            log.warning("bad request on %s: %s", self.key, exc)
            query.reply_err(f"bad request for {self.service.type}: {exc}")
            return
        try:
            response = self._handler(request)
            query.reply(self.key, encode(response, resp_type), attachment=query.attachment)
        except Exception as exc:  # noqa: BLE001 - the error goes back to the caller
            log.exception("service %s failed", self.service.name)
            query.reply_err(f"{type(exc).__name__}: {exc}")

    def close(self) -> None:
        """Undeclare the queryable (ends the worker thread) and its graph token."""
        self._token.undeclare()
        self._queryable.undeclare()


class Bus:
    """One process's connection to the bus; everything is named through `schemas.registry`."""

    def __init__(self, settings: BusSettings, process: str) -> None:
        self.settings = settings
        self.process = check_node_name(process)  # it names the process's node in the ROS 2 graph
        self.session = open_session(settings)
        self._announces = settings.role is registry.Role.ROBOT
        self._entity_ids = itertools.count()
        self._closables: list[Any] = []
        self._publishers: dict[tuple[str, bool], Publisher] = {}
        self._clients: dict[str, ServiceClient] = {}
        self._clients_lock = threading.Lock()
        self._token: Any = None
        self._node_token = self.graph_token("NN")

    def key(self, name: str, type_name: str) -> str:
        """rmw_zenoh key of a name under this robot's namespace."""
        return entity_key(self.settings.domain, qualify(name, self.settings.robot), type_name)

    def graph_entity(
        self, kind: str, name: str = "", type_name: str = "", qos: registry.QoS | None = None
    ) -> graph.GraphEntity:
        """This process's node (NN) or one of its entities in the ROS 2 graph, with the next entity id."""
        return graph.GraphEntity(
            self.settings.domain, str(self.session.info.zid()), 0, next(self._entity_ids) if kind != "NN" else 0,
            kind, "/" + self.settings.robot, self.process,
            qualify(name, self.settings.robot) if name else "", type_name, qos,
        )

    def announce(self, entity: graph.GraphEntity) -> Any:
        """Declare an entity's rmw_zenoh graph liveliness token (the stack's processes only: a remote role watches
        the graph without joining it)."""
        if not self._announces:
            return _Unannounced()
        return self.session.liveliness().declare_token(entity.token())

    def graph_token(
        self, kind: str, name: str = "", type_name: str = "", qos: registry.QoS | None = None
    ) -> Any:
        """Declare the graph token of a new entity of this process."""
        return self.announce(self.graph_entity(kind, name, type_name, qos))

    def graph(self, timeout: float = 2.0) -> list[graph.ParsedToken]:
        """Every graph entity currently alive in this domain."""
        found: dict[str, graph.ParsedToken] = {}  # by key: a session's own tokens answer locally and via the router
        for reply in self.session.liveliness().get(f"{graph.PREFIX}/{self.settings.domain}/**", timeout=timeout):
            if reply.ok is not None and (parsed := graph.parse_token(key := str(reply.ok.key_expr))) is not None:
                found[key] = parsed
        return list(found.values())

    def publisher(self, topic: str, lossless: bool = False) -> Publisher:
        """The publisher of a registry topic, declared on first use; `lossless` blocks instead of dropping under
        congestion (lockstep runs, where every sample must reach mapping before the sim-time barrier opens)."""
        spec = registry.topic(topic)
        if (known := self._publishers.get((spec.name, lossless))) is not None:
            return known
        if self.settings.role not in spec.writers:
            raise BusError(f"the {self.settings.role.value} role may not publish on {spec.name} (the router would "
                           f"drop it)")
        self._publishers[(spec.name, lossless)] = self._keep(Publisher(self, spec, lossless))
        return self._publishers[(spec.name, lossless)]

    def may_read(self, topic: str) -> bool:
        """Whether this process's role may read a registry topic."""
        return self.settings.role in registry.topic(topic).readers

    def subscribe(self, topic: str, callback: Callable[[ReceivedSample], None]) -> Subscriber:
        """Declare a subscriber on a registry topic."""
        spec = registry.topic(topic)
        if not self.may_read(topic):
            raise BusError(f"the {self.settings.role.value} role may not read {spec.name} (the router would drop it)")
        return self._keep(Subscriber(self, spec, callback))

    def serve(self, service: str, handler: Callable[[Any], Any]) -> ServiceServer:
        """Serve a registry service with `handler(request) -> response`."""
        spec = registry.service(service)
        if self.settings.role not in spec.servers:
            raise BusError(f"the {self.settings.role.value} role may not serve {spec.name} (the router would drop it)")
        return self._keep(ServiceServer(self, spec, handler))

    def call(self, service: str, request: Any, timeout: float = 10.0) -> Any:
        """Call a registry service and return its decoded response; raises BusError subclasses."""
        spec = registry.service(service)
        if self.settings.role not in spec.callers:
            raise BusError(f"the {self.settings.role.value} role may not call {spec.name} (the router would drop it)")
        with self._clients_lock:
            if (client := self._clients.get(spec.name)) is None:
                client = self._clients[spec.name] = self._keep(ServiceClient(self, spec))
        payload = encode(request, f"{spec.type}_Request")
        replies = self.session.get(
            client.key, payload=payload, attachment=client.attachment(), timeout=timeout,
            consolidation=zenoh.ConsolidationMode.NONE, target=zenoh.QueryTarget.ALL_COMPLETE,
        )
        for reply in replies:
            if reply.ok is not None:
                return decode(reply.ok.payload.to_bytes(), f"{spec.type}_Response")
            message = reply.err.payload.to_string()
            if message.strip() == "Timeout":  # Zenoh's own reply when the query times out
                raise ServiceUnavailable(f"{service}: no reply within {timeout:.1f} s")
            raise ServiceFailed(f"{service}: {message}")
        raise ServiceUnavailable(f"{service}: no server answered (is its process up?)")

    def declare_alive(self) -> None:
        """Declare this process's liveliness token (readiness and health)."""
        if self.settings.role is not registry.Role.ROBOT:
            raise BusError(f"the {self.settings.role.value} role may not declare a process token: only the "
                           f"stack's processes may")
        key = registry.liveliness_key(self.settings.domain, self.settings.robot, self.process)
        self._token = self.session.liveliness().declare_token(key)

    def alive_processes(self, timeout: float = 2.0) -> set[str]:
        """Names of the processes whose liveliness tokens are up now."""
        prefix = registry.liveliness_prefix(self.settings.domain, self.settings.robot)
        names = set()
        for reply in self.session.liveliness().get(prefix, timeout=timeout):
            if reply.ok is not None:
                names.add(str(reply.ok.key_expr).rsplit("/", 1)[-1])
        return names

    def _keep(self, entity: Any) -> Any:
        self._closables.append(entity)
        return entity

    def close(self) -> None:
        """Undeclare everything and close the session."""
        if self._token is not None:
            self._token.undeclare()
            self._token = None
        for entity in reversed(self._closables):
            try:
                entity.close()
            except Exception as exc:  # noqa: BLE001 - shutting down anyway
                log.debug("close %s: %s", entity, exc)
        self._closables.clear()
        self._publishers.clear()
        self._node_token.undeclare()
        self.session.close()

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
