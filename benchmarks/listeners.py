"""Outside subscribers for the fan-out benchmark: N sessions in one process, each on every topic a viewer reads.

They count samples without decoding them: a remote subscriber decodes on its own machine, and decoding 32
copies of every image here would take the stack's cores and measure this process instead of the router.
With --secure they join as the viewer role over mutual TLS, as a remote user would.

  python benchmarks/listeners.py ENDPOINT N [--secure DIR]   (prints "ready" once subscribed; counts until killed)
"""

from __future__ import annotations

import argparse
import threading
from pathlib import Path

from common import machine  # noqa: F401 - puts the project on the path

from bus.session import Bus
from bus.settings import BusSettings
from schemas import registry
from schemas.registry import Role


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("endpoint")
    parser.add_argument("sessions", type=int)
    parser.add_argument("--secure", type=Path, help="credentials folder: join as the viewer over mutual TLS")
    args = parser.parse_args()
    settings = BusSettings(endpoint=args.endpoint, secure_dir=args.secure, role=Role.VIEWER if args.secure
                           else Role.ROBOT, connect_timeout_s=60)
    topics = [t for t in registry.TOPICS.values() if Role.VIEWER in t.readers]
    buses = [Bus(settings, f"listener{i}") for i in range(args.sessions)]
    counts = [0] * args.sessions
    for i, bus in enumerate(buses):
        for topic in topics:
            bus.session.declare_subscriber(bus.key(topic.name, topic.type),
                                           lambda _s, i=i: counts.__setitem__(i, counts[i] + 1))
    print("ready", flush=True)
    threading.Event().wait()


if __name__ == "__main__":
    main()
