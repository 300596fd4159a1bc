"""The graph and rate views of `iqa nodes` and `iqa topics hz|info`, from tokens and sample times alone."""

from __future__ import annotations

import pytest

from iqa.introspect import nodes_of, rate_of, topic_endpoints
from schemas.graph import GraphEntity, parse_token
from schemas.registry import topic


def _token(kind: str, node: str, name: str = "", type_name: str = "") -> object:
    qos = topic(name.rsplit("/", 1)[-1]).qos if name else None
    entity = GraphEntity(0, "abc", 0, 1, kind, "/robot0", node, f"/robot0/{name}" if name else "", type_name, qos)
    return parse_token(entity.token())


def test_nodes_gather_their_entities_and_hide_the_asker() -> None:
    tokens = [_token("NN", "sim_bridge"), _token("MP", "sim_bridge", "scan_front", "sensor_msgs/msg/LaserScan"),
              _token("MS", "mapping", "scan_front", "sensor_msgs/msg/LaserScan"), _token("NN", "iqa_nodes")]
    found = {n.name: n.as_dict() for n in nodes_of(tokens, hide={"/robot0/iqa_nodes"})}
    assert set(found) == {"/robot0/sim_bridge", "/robot0/mapping"}  # mapping: known by its entity alone
    assert found["/robot0/sim_bridge"]["publishes"] == ["/robot0/scan_front"]
    assert found["/robot0/mapping"]["subscribes"] == ["/robot0/scan_front"]
    ends = topic_endpoints(tokens, "/robot0/scan_front")
    assert ends == {"publishers": ["/robot0/sim_bridge"], "subscribers": ["/robot0/mapping"],
                    "announced_types": ["sensor_msgs/msg/LaserScan"]}


def test_the_rate_by_stamp_bends_neither_for_a_reset_nor_a_lost_sample_and_the_wall_rate_is_arrivals() -> None:
    arrivals = [0.0, 0.05, 0.30, 0.31, 0.50, 0.6]
    stamps = [1.0, 1.1, 1.2, 0.0, 0.1, 0.3]  # a reset between the third and the fourth; 0.2 lost
    rate = rate_of(arrivals, stamps)
    assert rate.samples == 6 and rate.stamp_hz == pytest.approx(10.0) and rate.missed == 1
    assert rate.wall_hz == pytest.approx(5 / 0.6) and rate.wall_min_gap == pytest.approx(0.01)
    assert rate.wall_max_gap == pytest.approx(0.25)
    assert rate_of([0.0, 1.0], [None, None]).stamp_hz is None  # no stamps: the wall rate alone
