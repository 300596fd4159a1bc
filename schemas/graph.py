"""rmw_zenoh graph liveliness tokens: how ROS 2 tools (and `iqa topics`) discover our entities.

Format (rmw_zenoh design): `@ros2_lv/<domain>/<zid>/<nid>/<eid>/<kind>/<enclave>/<namespace>/<node>`
followed, for publishers (MP), subscriptions (MS), services (SS) and clients (SC), by
`/<mangled name>/<dds type>/<type hash>/<qos>`. Slashes inside names are mangled to `%`,
and an empty enclave or namespace is `%`.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import xxhash

from schemas.keys import dds_type_name
from schemas.registry import Durability, QoS, Reliability
from schemas.types import type_hash

PREFIX = "@ros2_lv"
ENTITY_KINDS = ("NN", "MP", "MS", "SS", "SC")
_RELIABILITY = {Reliability.RELIABLE: "1", Reliability.BEST_EFFORT: "2"}
_DURABILITY = {Durability.TRANSIENT_LOCAL: "1", Durability.VOLATILE: "2"}


def mangle(name: str) -> str:
    """Replace `/` by `%` (rmw_zenoh's mangling); empty becomes `%`."""
    return name.replace("/", "%") if name else "%"


def demangle(name: str) -> str:
    """Inverse of `mangle`."""
    return "" if name == "%" else name.replace("%", "/")


def qos_string(qos: QoS | None) -> str:
    """rmw_zenoh's compact QoS string: reliability:durability:history,depth:deadline:lifespan:liveliness."""
    if qos is None:
        return "::,:,:,:,,"
    return f"{_RELIABILITY[qos.reliability]}:{_DURABILITY[qos.durability]}:1,{qos.depth}:,:,:,,"


@dataclass(frozen=True)
class GraphEntity:
    """One entry of the ROS 2 graph as carried by a liveliness token."""

    domain: int
    zid: str
    node_id: int
    entity_id: int
    kind: str
    namespace: str
    node: str
    name: str = ""
    type_name: str = ""
    qos: QoS | None = None

    def token(self) -> str:
        """The liveliness key expression of this entity."""
        head = (
            f"{PREFIX}/{self.domain}/{self.zid}/{self.node_id}/{self.entity_id}/{self.kind}/%/"
            f"{mangle(self.namespace)}/{self.node}"
        )
        if self.kind == "NN":
            return head
        return (
            f"{head}/{mangle(self.name)}/{dds_type_name(self.type_name)}/{type_hash(self.type_name)}/"
            f"{qos_string(self.qos)}"
        )


@dataclass(frozen=True)
class ParsedToken:
    """What `iqa topics` reads back from a token."""

    kind: str
    node: str
    name: str
    dds_type: str
    namespace: str = ""


def parse_token(key: str) -> ParsedToken | None:
    """Parse a graph token; None if it is not one."""
    parts = key.split("/")
    if len(parts) < 9 or parts[0] != PREFIX or parts[5] not in ENTITY_KINDS:
        return None
    if parts[5] == "NN":
        return ParsedToken("NN", parts[8], "", "", demangle(parts[7]))
    if len(parts) < 12:
        return None
    return ParsedToken(parts[5], parts[8], demangle(parts[9]), parts[10], demangle(parts[7]))


def entity_gid(token_key: str) -> bytes:
    """An entity's 16-byte GID as rmw_zenoh derives it: the XXH3 128-bit hash of its liveliness key expression,
    its low 64 bits then its high 64 bits, each little-endian (rmw_zenoh_cpp's liveliness_utils.cpp)."""
    h = xxhash.xxh3_128_intdigest(token_key.encode())
    return struct.pack("<QQ", h & 0xFFFF_FFFF_FFFF_FFFF, h >> 64)


def ros_type_name(dds_type: str) -> str:
    """DDS type name back to the ROS one: `std_msgs::msg::dds_::String_` -> `std_msgs/msg/String`."""
    pkg, kind, _, name = dds_type.split("::")
    return f"{pkg}/{kind}/{name.rstrip('_')}"
