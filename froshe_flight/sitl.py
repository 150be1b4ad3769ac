"""`froshe sitl`: N emulated PX4 vehicles in one process, on PX4 SITL's UDP ports.

Instance i: sysid i+1; API link local 14580+i -> remote 14540+i (MAVSDK `udpin://0.0.0.0:
14540+i`), GCS link local 18570+i -> remote 14550 (QGroundControl, MAVProxy). The shared
simulation clock is paced to wall time x speed factor; this module and the CLI are the only
places that read the wall clock.
"""
from __future__ import annotations

import signal
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from froshe_flight.clock import SimClock
from froshe_flight.frames import GeoOrigin
from froshe_flight.mavlink.link import LinkKind
from froshe_flight.mavlink.transport import UdpTransport
from froshe_flight.px4.autopilot import Autopilot
from froshe_flight.settings import load_settings
from froshe_flight.sim.lidar import Lidar, LidarConfig
from froshe_flight.sim.world import World
from froshe_flight.vehicle import DEFAULT_HOME, Simulation, SitlVehicle, Vehicle

API_LOCAL, API_REMOTE, GCS_LOCAL, GCS_REMOTE = 14580, 14540, 18570, 14550
SPAWN_SPACING_M = 3.0


def api_remote_port(instance: int) -> int:
    return API_REMOTE + instance if instance <= 9 else 14549     # PX4: instances > 9 share 14549


@dataclass
class Fleet:
    sim: Simulation
    units: list[SitlVehicle] = field(default_factory=list)
    world: World | None = None

    @property
    def autopilots(self) -> list[Autopilot]:
        return [u.autopilot for u in self.units]

    @property
    def clock(self) -> SimClock:
        return self.sim.clock

    def close(self) -> None:
        for ap in self.autopilots:
            ap.close()


def spawn_points(n: int, home=DEFAULT_HOME, spacing_m: float = SPAWN_SPACING_M):
    origin = GeoOrigin(*home)
    return [(*origin.to_geodetic(0.0, spacing_m * i, 0.0)[:2], home[2]) for i in range(n)]


def build_fleet(n: int, home=DEFAULT_HOME, airframes=("x500",), seed: int = 0,
                speed_factor: float = 1.0, state_dir: Path | None = None,
                settings: dict | None = None, spawns=None, yaw_rad: float = 0.0,
                log_root: Path | None = None) -> Fleet:
    """Vehicles and their autopilots on one clock (no links yet). Each logs its flights as
    ULog under `log_root`/vehicle<i> if given, else under its state folder (none without one)."""
    settings = settings or load_settings()
    clock = SimClock(int(settings["rates_hz"]["physics"]))
    sim = Simulation(clock)
    fleet = Fleet(sim)
    for i, where in enumerate(spawns or spawn_points(n, home)):
        vehicle = Vehicle(clock, airframes[i % len(airframes)], home=where, yaw_rad=yaw_rad,
                          seed=seed * 1000 + i, settings=settings)
        log_dir = Path(log_root) / f"vehicle{i}" if log_root is not None else None
        unit = SitlVehicle(vehicle, Autopilot(vehicle.fc, instance=i, state_dir=state_dir,
                                              speed_factor=speed_factor, log_dir=log_dir))
        fleet.units.append(unit)
        sim.vehicles.append(unit)
    return fleet


def add_udp_links(fleet: Fleet, host: str = "127.0.0.1", gcs_host: str | None = None) -> None:
    for i, ap in enumerate(fleet.autopilots):
        ap.add_link(UdpTransport((host, API_LOCAL + i), (host, api_remote_port(i))),
                    LinkKind.ONBOARD, "api")
        ap.add_link(UdpTransport((host, GCS_LOCAL + i), (gcs_host or host, GCS_REMOTE)),
                    LinkKind.NORMAL, "gcs")


def connection_strings(i: int) -> dict[str, str]:
    return {"mavsdk": f"udpin://0.0.0.0:{api_remote_port(i)}",
            "pymavlink": f"udpin:0.0.0.0:{api_remote_port(i)}",
            "gcs": f"udpin:0.0.0.0:{GCS_REMOTE}"}


class RealTimePacer:
    """Holds simulated time to wall time x speed factor (the one wall-clock reader)."""

    def __init__(self, clock: SimClock, speed_factor: float):
        self.clock = clock
        self.speed_factor = speed_factor
        self._wall0 = time.monotonic()
        self._sim0 = clock.time_s

    def wall_elapsed(self) -> float:
        return time.monotonic() - self._wall0

    def pace(self) -> None:
        ahead = (self.clock.time_s - self._sim0) / self.speed_factor - self.wall_elapsed()
        if ahead > 0:
            time.sleep(ahead)


def run_realtime(fleet: Fleet, speed_factor: float, duration_s: float | None = None,
                 stop=None) -> None:
    """Step the fleet at wall time x speed factor until `stop()` or `duration_s` sim seconds."""
    pacer = RealTimePacer(fleet.clock, speed_factor)
    t_end = None if duration_s is None else fleet.clock.time_s + duration_s
    batch = max(1, fleet.clock.physics_rate_hz // 250)
    while not (stop and stop()) and (t_end is None or fleet.clock.time_s < t_end):
        for _ in range(batch):
            fleet.sim.step()
        pacer.pace()


def build_world_fleet(world: World, n: int, airframes=("x500",), seed: int = 0,
                      speed_factor: float = 1.0, state_dir: Path | None = None,
                      lidar_config: LidarConfig = LidarConfig(), log_root: Path | None = None) -> Fleet:
    """A fleet spawned at the world's start (yaw north), each vehicle carrying a LiDAR."""
    origin = GeoOrigin(*world.home)
    spawns = [(*origin.to_geodetic(x, y, 0.0)[:2], world.home[2]) for x, y in world.spawn_points(n)]
    fleet = build_fleet(n, world.home, airframes, seed, speed_factor, state_dir, spawns=spawns,
                        log_root=log_root)
    for i, unit in enumerate(fleet.units):
        rng = np.random.default_rng(np.random.SeedSequence([seed, i, 7]))
        unit.attach_lidar(Lidar(world, lidar_config, rng), origin)
    fleet.world = world
    return fleet


def serve(n: int, speed_factor: float, home, airframes, seed: int, state_dir: Path,
          tlog_dir: Path | None, host: str, duration_s: float | None, out=print,
          world: World | None = None) -> int:
    if world is not None:
        fleet = build_world_fleet(world, n, airframes, seed, speed_factor, state_dir)
        out(f"world {world.name}: {world.area_m2():.0f} m^2, {len(world.trees)} trees, "
            f"origin {world.home}")
    else:
        fleet = build_fleet(n, home, airframes, seed, speed_factor, state_dir)
    add_udp_links(fleet, host)
    if tlog_dir is not None:
        for ap in fleet.autopilots:
            ap.start_tlogs(tlog_dir)
    for i, unit in enumerate(fleet.units):
        cs = connection_strings(i)
        out(f"vehicle {i}: sysid {unit.autopilot.sysid} {unit.vehicle.airframe.name} | MAVSDK {cs['mavsdk']} | "
            f"pymavlink {cs['pymavlink']} | GCS (QGC/MAVProxy) {cs['gcs']}")
    out(f"-- SITL running at {speed_factor:g}x real time (Ctrl-C to stop)", flush=True)
    stopping = {"flag": False}

    def on_signal(signum, frame):
        stopping["flag"] = True
    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        run_realtime(fleet, speed_factor, duration_s, lambda: stopping["flag"])
    finally:
        fleet.close()
        for s, h in previous.items():
            signal.signal(s, h)
    out(f"-- SITL stopped at simulated time {fleet.clock.time_s:.1f} s", flush=True)
    return 0
