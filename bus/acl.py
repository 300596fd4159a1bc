"""The router's access control, generated from the registry's roles: default deny, then what each role may do.

Flows are seen from the router: `ingress` is a message from a client into the router, `egress` one from the
router out to a client. Reading a topic takes a subscriber declaration in and the samples out; a late reader's
history query goes to the publishers' caches (`<key>/@adv/...`, which `**` does not reach) and is answered with
samples on the data key itself. A service call is a
query in and its reply out. Only the robot role sends samples, replies and liveliness tokens into the router.
"""

from __future__ import annotations

from typing import Any

from bus.credentials import common_name
from schemas import graph, registry
from schemas.keys import entity_key, qualify
from schemas.registry import Role

ALL_MESSAGES = ("put", "delete", "declare_subscriber", "query", "declare_queryable", "reply",
                "liveliness_token", "declare_liveliness_subscriber", "liveliness_query")


def topic_key(topic: registry.Topic, domain: int, robot: str) -> str:
    """The data key of a topic in one robot's namespace."""
    return entity_key(domain, qualify(topic.name, robot), topic.type)


def service_key(service: registry.Service, domain: int, robot: str) -> str:
    """The query key of a service in one robot's namespace."""
    return entity_key(domain, qualify(service.name, robot), service.type)


def cache_key(data_key: str) -> str:
    """The key expression of the advanced publishers' caches and liveliness tokens of one data key."""
    return f"{data_key}/@adv/**"


def liveliness_keys(domain: int, robot: str) -> list[str]:
    """The stack's liveliness: process tokens and the ROS 2 graph tokens."""
    return [registry.liveliness_prefix(domain, robot), f"{graph.PREFIX}/{domain}/**"]


def _rule(rule_id: str, messages: list[str], flow: str | None, keys: list[str]) -> dict[str, Any]:
    rule: dict[str, Any] = {"id": rule_id, "messages": messages, "permission": "allow", "key_exprs": keys}
    rule["flows"] = [flow] if flow else ["ingress", "egress"]
    return rule


def robot_rules(domain: int, robot: str) -> list[dict[str, Any]]:
    """The stack's processes: every message on every registry key, its caches and the liveliness keys."""
    data = [topic_key(t, domain, robot) for t in registry.TOPICS.values()]
    services = [service_key(s, domain, robot) for s in registry.SERVICES.values()]
    keys = data + [cache_key(k) for k in data] + services + liveliness_keys(domain, robot)
    return [_rule("robot-all", list(ALL_MESSAGES), None, keys)]


def remote_rules(role: Role, domain: int, robot: str) -> list[dict[str, Any]]:
    """A remote role: read the topics and call the services the registry grants it; see liveliness."""
    readable = [topic_key(t, domain, robot) for t in registry.TOPICS.values() if role in t.readers]
    writable = [topic_key(t, domain, robot) for t in registry.TOPICS.values() if role in t.writers]
    callable_ = [service_key(s, domain, robot) for s in registry.SERVICES.values() if role in s.callers]
    servable = [service_key(s, domain, robot) for s in registry.SERVICES.values() if role in s.servers]
    caches = [cache_key(k) for k in readable]
    alive = liveliness_keys(domain, robot)
    r = role.value
    rules = [
        _rule(f"{r}-subscribe", ["declare_subscriber"], "ingress", readable),
        _rule(f"{r}-samples", ["put", "delete", "reply"], "egress", readable),  # a cache replies with the data key
        _rule(f"{r}-history-ask", ["query", "declare_liveliness_subscriber", "liveliness_query"], "ingress", caches),
        _rule(f"{r}-history-get", ["reply", "liveliness_token"], "egress", caches),
        _rule(f"{r}-liveliness-ask", ["declare_liveliness_subscriber", "liveliness_query"], "ingress", alive),
        _rule(f"{r}-liveliness-get", ["liveliness_token"], "egress", alive),
    ]
    if callable_:
        rules += [_rule(f"{r}-call", ["query"], "ingress", callable_),
                  _rule(f"{r}-replies", ["reply"], "egress", callable_)]
    if writable:  # no remote role publishes today; an entry that grants it opens exactly this
        rules.append(_rule(f"{r}-publish", ["put", "delete"], "ingress", writable))
    if servable:
        rules += [_rule(f"{r}-serve", ["declare_queryable", "reply"], "ingress", servable),
                  _rule(f"{r}-queries", ["query"], "egress", servable)]
    return rules


def subject(role: Role) -> dict[str, Any]:
    """A role's subject: its certificate's CN and its user name, both required (Zenoh ANDs them)."""
    return {"id": role.value, "cert_common_names": [common_name(role)], "usernames": [role.value]}


def access_control(domain: int, robot: str) -> dict[str, Any]:
    """The `access_control` section of the router's Zenoh config."""
    policies, rules = [], []
    for role in Role:
        role_rules = robot_rules(domain, robot) if role is Role.ROBOT else remote_rules(role, domain, robot)
        rules += role_rules
        policies.append({"id": f"{role.value}-policy", "rules": [r["id"] for r in role_rules],
                         "subjects": [role.value]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": [subject(role) for role in Role], "policies": policies}
