"""The type store: ROS 2 Jazzy's standard messages plus our own `.msg`/`.srv` files, CDR and RIHS01."""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Any

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

PACKAGE = "iqa_msgs"
SCHEMA_DIR = Path(__file__).resolve().parent
SERVICE_EVENT_INFO = "service_msgs/msg/ServiceEventInfo"

# Jazzy's service_msgs/ServiceEventInfo carries `uint8[16] client_gid`; the copy bundled with rosbags
# says `char[16]`, which changes every service type hash. This is the definition Jazzy ships.
_SERVICE_EVENT_INFO_MSG = """\
uint8 REQUEST_SENT=0
uint8 REQUEST_RECEIVED=1
uint8 RESPONSE_SENT=2
uint8 RESPONSE_RECEIVED=3
uint8 event_type
builtin_interfaces/Time stamp
uint8[16] client_gid
int64 sequence_number
"""


class SchemaError(ValueError):
    """A message or service definition that cannot be used."""


def _fix_srv_names(obj: Any, srv_type: str) -> Any:
    """Undo rosbags' names inside a service: its own parts are `pkg/srv/X_Request` etc., other bare
    names are messages of the same package (`pkg/msg/X`)."""
    if isinstance(obj, str):
        if "/srv/msg/" not in obj:
            return obj
        pkg, name = obj.split("/srv/msg/", 1)
        own = obj.replace("/srv/msg/", "/srv/")
        return own if own == srv_type or own.startswith(f"{srv_type}_") else f"{pkg}/msg/{name}"
    if isinstance(obj, tuple):
        return tuple(_fix_srv_names(x, srv_type) for x in obj)
    if isinstance(obj, list):
        return [_fix_srv_names(x, srv_type) for x in obj]
    return obj


def service_part_definitions(srv_type: str, text: str) -> dict[str, Any]:
    """Field definitions of a service's Request, Response, Event and service type itself (REP 2011)."""
    if text.count("\n---") != 1 and not text.startswith("---"):
        raise SchemaError(f"{srv_type}: a .srv file needs exactly one '---' separator")
    request, response = (part.strip("\n") + "\n" for part in text.split("---", 1))
    types: dict[str, Any] = {}
    types.update(get_types_from_msg(request, f"{srv_type}_Request"))
    types.update(get_types_from_msg(response, f"{srv_type}_Response"))
    event = (
        f"service_msgs/ServiceEventInfo info\n{srv_type}_Request[<=1] request\n"
        f"{srv_type}_Response[<=1] response\n"
    )
    types.update(get_types_from_msg(event, f"{srv_type}_Event"))
    whole = (
        f"{srv_type}_Request request_message\n{srv_type}_Response response_message\n"
        f"{srv_type}_Event event_message\n"
    )
    types.update(get_types_from_msg(whole, srv_type))
    return {_fix_srv_names(k, srv_type): _fix_srv_names(v, srv_type) for k, v in types.items()}


def own_definitions(schema_dir: Path = SCHEMA_DIR) -> dict[str, Any]:
    """Field definitions of every `.msg` and `.srv` file of our package."""
    types: dict[str, Any] = {}
    for path in sorted((schema_dir / "msg").glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"{PACKAGE}/msg/{path.stem}"))
    for path in sorted((schema_dir / "srv").glob("*.srv")):
        types.update(service_part_definitions(f"{PACKAGE}/srv/{path.stem}", path.read_text()))
    return types


def build_typestore(extra: dict[str, Any] | None = None) -> Typestore:
    """A fresh type store: Jazzy standard types (with Jazzy's ServiceEventInfo), ours, and `extra`."""
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    types = {k: v for k, v in jazzy.fielddefs.items() if k != SERVICE_EVENT_INFO}
    types.update(get_types_from_msg(_SERVICE_EVENT_INFO_MSG, SERVICE_EVENT_INFO))
    types.update(own_definitions())
    types.update(extra or {})
    store = get_typestore(Stores.EMPTY)
    store.register(types)
    return store


@cache
def typestore() -> Typestore:
    """The process-wide type store."""
    return build_typestore()


def new(type_name: str, **fields: Any) -> Any:
    """Construct a message object of a registered type."""
    return typestore().types[type_name](**fields)


def encode(msg: Any, type_name: str) -> bytes:
    """Serialize a message object to CDR (with its 4-byte encapsulation header)."""
    return bytes(typestore().serialize_cdr(msg, type_name))


def decode(payload: bytes | memoryview, type_name: str) -> Any:
    """Deserialize CDR bytes into a message object; raises on malformed input."""
    return typestore().deserialize_cdr(bytes(payload), type_name)


@cache
def type_hash(type_name: str) -> str:
    """RIHS01 hash of a message or service type, as rosidl computes it."""
    return typestore().hash_rihs01(type_name)


_NUMPY_OF = {"bool": "bool", "byte": "uint8", "char": "uint8", "int8": "int8", "uint8": "uint8", "int16": "int16",
             "uint16": "uint16", "int32": "int32", "uint32": "uint32", "int64": "int64", "uint64": "uint64",
             "float32": "float32", "float64": "float64"}
MAX_PLAIN_ITEMS = 100_000  # items of one sequence built from plain data


def from_plain(type_name: str, data: Any, where: str = "") -> Any:
    """A message of a registered type from plain data (parsed YAML or JSON): a field left out takes its zero value;
    an unknown field, a wrong kind of value or an oversized sequence is a SchemaError naming the field."""
    import numpy as np
    from rosbags.interfaces import Nodetype

    store = typestore()
    if type_name not in store.fielddefs:
        raise SchemaError(f"unknown type {type_name!r}")
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise SchemaError(f"{where or type_name}: expected a mapping of fields, got {type(data).__name__}")
    fields = dict(store.fielddefs[type_name][1])
    if unknown := sorted(set(data) - set(fields)):
        raise SchemaError(f"{where or type_name}: unknown field {unknown[0]!r}; {type_name} has "
                          f"{', '.join(fields) or 'no fields'}")

    def value(desc: Any, raw: Any, path: str) -> Any:
        kind, detail = desc
        if kind is Nodetype.NAME:
            return from_plain(detail, raw, path)
        if kind is Nodetype.BASE:
            base = detail[0]
            if raw is None:
                return "" if base == "string" else (False if base == "bool" else np.dtype(_NUMPY_OF[base]).type(0))
            if base == "string":
                if not isinstance(raw, str):
                    raise SchemaError(f"{path}: expected a string, got {raw!r}")
                return raw
            if base == "bool":
                if not isinstance(raw, bool):
                    raise SchemaError(f"{path}: expected true or false, got {raw!r}")
                return raw
            if isinstance(raw, bool) or not isinstance(raw, int | float):
                raise SchemaError(f"{path}: expected a number, got {raw!r}")
            if base.startswith(("int", "uint", "byte", "char")) and not float(raw).is_integer():
                raise SchemaError(f"{path}: expected an integer, got {raw!r}")
            info = np.finfo if base.startswith("float") else np.iinfo
            limits = info(_NUMPY_OF[base])
            if not limits.min <= raw <= limits.max:
                raise SchemaError(f"{path}: {raw!r} does not fit {base}")
            return np.dtype(_NUMPY_OF[base]).type(raw)
        sub, length = detail
        items = [] if raw is None else raw
        if not isinstance(items, list):
            raise SchemaError(f"{path}: expected a list, got {type(raw).__name__}")
        if kind is Nodetype.ARRAY and raw is not None and len(items) != length:
            raise SchemaError(f"{path}: expected {length} items, got {len(items)}")
        if len(items) > MAX_PLAIN_ITEMS or (kind is Nodetype.SEQUENCE and length and len(items) > length):
            raise SchemaError(f"{path}: too many items ({len(items)})")
        built = [value(sub, x, f"{path}[{i}]") for i, x in enumerate(items)]
        if kind is Nodetype.ARRAY and raw is None:
            built = [value(sub, None, f"{path}[{i}]") for i in range(length)]
        if sub[0] is Nodetype.BASE and sub[1][0] != "string":
            return np.array(built, dtype=_NUMPY_OF[sub[1][0]])
        return built

    return new(type_name, **{name: value(desc, data.get(name), f"{where or type_name}.{name}")
                             for name, desc in fields.items()})
