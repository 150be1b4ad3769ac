"""A real-time `froshe sitl` fleet on its UDP ports, run in a thread so tests can read truth."""
from __future__ import annotations

import threading
from contextlib import contextmanager

from froshe_flight.sitl import add_udp_links, build_fleet, run_realtime


@contextmanager
def running_fleet(n: int = 1, speed_factor: float = 1.0, state_dir=None, **kw):
    fleet = build_fleet(n, speed_factor=speed_factor, state_dir=state_dir, **kw)
    add_udp_links(fleet)
    stop = threading.Event()
    thread = threading.Thread(target=run_realtime, args=(fleet, speed_factor),
                              kwargs={"stop": stop.is_set}, daemon=True)
    thread.start()
    try:
        yield fleet
    finally:
        stop.set()
        thread.join(timeout=10)
        fleet.close()
