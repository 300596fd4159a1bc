"""What the mapping node publishes, and how: the pose chain that lockstep barriers wait on never drops."""

from __future__ import annotations

from bus.session import Bus
from schemas.registry import TopicName
from services.mapping.node import MappingNode
from services.mapping.settings import MappingSettings, MemorySettings


def test_map_to_odom_blocks_under_congestion_like_odometry(bus_settings, tmp_path) -> None:
    # tf is a sensor topic (best effort), but mapping's map->odom is half of every pose perception and the planner
    # pair a stamp with: dropped behind a queue of camera images, a lockstep episode would wait for it for ever
    settings = MappingSettings(bus=bus_settings, memory=MemorySettings(store=tmp_path / "memory.sqlite"))
    with Bus(bus_settings, "mapping") as bus:
        node = MappingNode(bus, settings)
        assert node.pubs[TopicName.TF].blocks and node.pubs[TopicName.ODOM].blocks
        # the sensor topic itself still drops for anyone else who publishes on it without asking
        assert not bus.publisher(TopicName.TF).blocks
