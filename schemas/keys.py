"""Zenoh key expressions and sample attachments in rmw_zenoh's format."""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass

from schemas.types import type_hash

_NAME_RE = re.compile(r"^/?[A-Za-z_~][A-Za-z0-9_/]*$")
_NODE_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def check_node_name(name: str) -> str:
    """A process's node name as ROS 2 accepts it (letters, digits, underscores; no leading digit); ValueError if not."""
    if not _NODE_RE.match(name):
        raise ValueError(f"invalid ROS node name {name!r}: letters, digits and underscores only, not starting with "
                         f"a digit")
    return name
ATTACHMENT_SIZE = 33
GID_SIZE = 16


def dds_type_name(type_name: str) -> str:
    """ROS type name to its DDS name: `std_msgs/msg/String` -> `std_msgs::msg::dds_::String_`."""
    parts = type_name.split("/")
    if len(parts) != 3 or parts[1] not in ("msg", "srv"):
        raise ValueError(f"not a ROS 2 type name: {type_name!r} (want pkg/msg/Name or pkg/srv/Name)")
    pkg, kind, name = parts
    return f"{pkg}::{kind}::dds_::{name}_"


def qualify(name: str, namespace: str = "") -> str:
    """Fully qualified ROS name of `name` in `namespace` (absolute names are kept)."""
    if not _NAME_RE.match(name) or "//" in name or name.endswith("/"):
        raise ValueError(f"invalid ROS name: {name!r}")
    if name.startswith("/"):
        return name
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return f"{ns}/{name}"


def entity_key(domain: int, name: str, type_name: str) -> str:
    """rmw_zenoh data key of a topic or service: `<domain>/<name>/<dds type>/<RIHS01 hash>`."""
    if domain < 0:
        raise ValueError(f"domain id must be >= 0, got {domain}")
    fq = qualify(name)
    return f"{domain}/{fq.lstrip('/')}/{dds_type_name(type_name)}/{type_hash(type_name)}"


@dataclass(frozen=True)
class Attachment:
    """rmw_zenoh's per-sample attachment: sequence number, source timestamp (ns) and source GID."""

    sequence_number: int
    source_timestamp: int
    source_gid: bytes

    def encode(self) -> bytes:
        """Serialize as zenoh-ext does: int64 LE, int64 LE, then the 16-byte GID with its length."""
        if len(self.source_gid) != GID_SIZE:
            raise ValueError(f"source_gid must be {GID_SIZE} bytes, got {len(self.source_gid)}")
        return struct.pack("<qqB", self.sequence_number, self.source_timestamp, GID_SIZE) + self.source_gid

    @classmethod
    def decode(cls, data: bytes) -> Attachment:
        """Parse an attachment; raises ValueError if it is not rmw_zenoh's 33-byte layout."""
        if len(data) != ATTACHMENT_SIZE:
            raise ValueError(f"attachment must be {ATTACHMENT_SIZE} bytes, got {len(data)}")
        seq, stamp, n = struct.unpack_from("<qqB", data)
        if n != GID_SIZE:
            raise ValueError(f"attachment GID length must be {GID_SIZE}, got {n}")
        return cls(seq, stamp, bytes(data[17:]))
