"""Outside subscribers for the fan-out benchmark: N sessions in one process, each on every topic a viewer reads.

They count samples without decoding them: a remote subscriber decodes on its own machine, and decoding 32
copies of every image here would take the stack's cores and measure this process instead of the router.

  python benchmarks/listeners.py ENDPOINT N   (prints "ready" once subscribed; samples counted until killed)
"""

from __future__ import annotations

import sys
import threading

from common import machine  # noqa: F401 - puts the project on the path

from bus.session import Bus
from bus.settings import BusSettings
from schemas import registry
from schemas.registry import Role


def main() -> None:
    endpoint, n = sys.argv[1], int(sys.argv[2])
    topics = [t for t in registry.TOPICS.values() if Role.VIEWER in t.readers]
    buses = [Bus(BusSettings(endpoint=endpoint), f"listener{i}") for i in range(n)]
    counts = [0] * n
    for i, bus in enumerate(buses):
        for topic in topics:
            bus.session.declare_subscriber(bus.key(topic.name, topic.type),
                                           lambda _s, i=i: counts.__setitem__(i, counts[i] + 1))
    print("ready", flush=True)
    threading.Event().wait()


if __name__ == "__main__":
    main()
