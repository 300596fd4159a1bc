"""Every schema round-trips through CDR; keys and attachments follow rmw_zenoh's design."""

from __future__ import annotations

import numpy as np
import pytest

from schemas import registry
from schemas.keys import Attachment, dds_type_name, entity_key, qualify
from schemas.types import decode, encode, own_definitions, type_hash, typestore


def sample_value(field_type: tuple, store) -> object:
    """A non-default value for one field definition (recursive)."""
    kind, detail = field_type
    if kind.name == "BASE":
        name = detail[0]
        if name == "string":
            return "xyz"
        if name == "bool":
            return True
        if name.startswith("float"):
            return 1.5
        return 3
    if kind.name == "NAME":
        return sample_message(detail, store)
    inner, count = detail
    if inner[0].name == "BASE" and inner[1][0] not in ("string", "bool"):
        dtype = {"float64": np.float64, "float32": np.float32, "uint8": np.uint8, "int8": np.int8,
                 "char": np.uint8, "uint16": np.uint16, "int16": np.int16, "uint32": np.uint32,
                 "int32": np.int32, "uint64": np.uint64, "int64": np.int64}[inner[1][0]]
        return np.arange(count or 2, dtype=dtype)
    return [sample_value(inner, store) for _ in range(count or 2)]


def sample_message(type_name: str, store) -> object:
    """A message of `type_name` with every field set."""
    fields = store.fielddefs[type_name][1]
    return store.types[type_name](**{name: sample_value(ft, store) for name, ft in fields})


def all_registry_types() -> list[str]:
    """Every topic type and every service Request/Response in the registry, plus our own types."""
    names = {t.type for t in registry.TOPICS.values()}
    for s in registry.SERVICES.values():
        names |= {f"{s.type}_Request", f"{s.type}_Response"}
    names |= set(own_definitions())
    return sorted(names)


@pytest.mark.parametrize("type_name", all_registry_types())
def test_every_schema_round_trips(type_name: str) -> None:
    store = typestore()
    msg = sample_message(type_name, store)
    payload = encode(msg, type_name)
    again = encode(decode(payload, type_name), type_name)
    assert payload == again
    assert payload[:4] == b"\x00\x01\x00\x00"  # CDR little-endian encapsulation header


def test_rmw_zenoh_chatter_vector() -> None:
    key = entity_key(0, "/chatter", "std_msgs/msg/String")
    assert key == (
        "0/chatter/std_msgs::msg::dds_::String_/"
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    )


def test_rmw_zenoh_service_hash_vector() -> None:
    from schemas.types import build_typestore, service_part_definitions

    store = build_typestore(service_part_definitions(
        "example_interfaces/srv/AddTwoInts", "int64 a\nint64 b\n---\nint64 sum\n"))
    assert store.hash_rihs01("example_interfaces/srv/AddTwoInts") == (
        "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"
    )


def test_namespaced_key_and_service_key() -> None:
    topic = registry.topic("scan_front")
    key = entity_key(3, qualify(topic.name, "robot0"), topic.type)
    assert key.startswith("3/robot0/scan_front/sensor_msgs::msg::dds_::LaserScan_/RIHS01_")
    srv = registry.service("sim/reset")
    assert dds_type_name(srv.type) == "iqa_msgs::srv::dds_::ResetSim_"
    assert type_hash(srv.type) != type_hash(f"{srv.type}_Request")


def test_attachment_is_33_bytes_and_round_trips() -> None:
    att = Attachment(42, 1_700_000_000_123_456_789, bytes(range(16)))
    data = att.encode()
    assert len(data) == 33
    assert data[:8] == (42).to_bytes(8, "little")
    assert data[16] == 16
    assert Attachment.decode(data) == att
    with pytest.raises(ValueError):
        Attachment.decode(data[:-1])


def test_attachment_matches_zenoh_ext_serializer() -> None:
    import zenoh

    att = Attachment(7, 123456789, bytes(range(16, 32)))
    ref = zenoh.ext.z_serialize((zenoh.ext.Int64(7), zenoh.ext.Int64(123456789),
                                 [zenoh.ext.UInt8(b) for b in range(16, 32)]))
    assert att.encode() == ref.to_bytes()


def test_bad_names_are_refused() -> None:
    with pytest.raises(ValueError):
        qualify("bad name")
    with pytest.raises(ValueError):
        dds_type_name("std_msgs/String")
    with pytest.raises(KeyError, match="known"):
        registry.topic("nope")


def test_garbage_does_not_decode() -> None:
    with pytest.raises(Exception):  # noqa: B017 - any decode failure is fine, it must not pass
        decode(b"\x00\x01\x00\x00\xff", registry.LASER_SCAN)


def test_a_request_from_plain_data_fills_zeros_and_names_what_is_wrong() -> None:
    from schemas.types import SchemaError, encode, from_plain

    req = from_plain("iqa_msgs/srv/FollowJointTrajectory_Request",
                     {"trajectory": {"joint_names": ["a"], "points": [{"positions": [0.1, 0.2]}]}})
    assert req.trajectory.points[0].positions.tolist() == [0.1, 0.2] and req.goal_tolerance == 0.0
    assert encode(req, "iqa_msgs/srv/FollowJointTrajectory_Request")  # a message CDR serializes
    wait = "iqa_msgs/srv/WaitIntegrated_Request"
    for bad, why in [({"nope": 1}, "unknown field 'nope'"), ({"timeout": "x"}, "timeout: expected a number"),
                     ({"stamp": {"sec": 1.5}}, "stamp.sec: expected an integer"),
                     ({"stamp": {"sec": 2**40}}, "does not fit int32"), ({"stamp": 3}, "expected a mapping"),
                     ([1], "expected a mapping")]:
        with pytest.raises(SchemaError, match=why):
            from_plain(wait, bad)
