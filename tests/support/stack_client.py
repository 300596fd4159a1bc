"""A separate client process: subscribes to every sensor stream and prints what it decoded (JSON)."""

from __future__ import annotations

import json
import os
import sys
import threading
import time

from bus.session import Bus
from bus.settings import BusSettings
from schemas import registry

TOPICS = ("scan_front", "scan_rear", "camera/color/image_raw", "camera/depth/image_raw", "camera/labels/image_raw",
          "camera/camera_info", "joint_states", "tf", "tf_static", "clock", "robot_description", "sim/scene",
          "sim/truth")


def main() -> None:
    """Collect one decoded message per topic (or time out) and print a summary."""
    endpoint, timeout = sys.argv[1], float(sys.argv[2])
    got: dict[str, str] = {}
    done = threading.Event()

    def on(topic: str):
        def cb(sample) -> None:
            got.setdefault(topic, type(sample.msg).__msgtype__ if hasattr(type(sample.msg), "__msgtype__")
                           else sample.msg.__msgtype__)
            if len(got) == len(TOPICS):
                done.set()
        return cb

    with Bus(BusSettings(endpoint=endpoint), "test_client") as bus:
        for t in TOPICS:
            bus.subscribe(t, on(t))
        done.wait(timeout)
    expected = {t: registry.topic(t).type for t in TOPICS}
    print(json.dumps({"received": got, "expected": expected, "pid": os.getpid(), "t": time.time()}))
    sys.stdout.flush()
    os._exit(0)


if __name__ == "__main__":
    main()
