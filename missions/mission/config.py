"""What a mission is told (its limits, rates and thresholds) and what it records."""
from __future__ import annotations

from dataclasses import dataclass, field

from froshe_flight.frames import GeoOrigin
from missions.area import Area, braking_margin_m, to_plane

FAILSAFE_TEXT_S = 2.0           # PX4 announces a failsafe (STATUSTEXT, WARNING or worse) as it acts
SETPOINT_HZ = 20.0
RECOVER_TIMEOUT_S = 30.0
RECOVER_INSET_M = 0.5           # the recovery point lies this much deeper than the braking margin
LINK_LOST_S = 3.0                  # three missed 1 Hz heartbeats (QGC, MAVSDK: 3 s)
OUTAGE_S = 1.0                     # a silence this long starves PX4's offboard (COM_OF_LOSS_T)


@dataclass
class MissionConfig:
    altitude_m: float = 2.0
    band_m: tuple[float, float] = (1.0, 4.0)
    v_max_m_s: float = 1.0                  # forest (paper): 1 m/s, 1 m/s^2; grass: 4, 2
    a_max_m_s2: float = 1.0
    v_z_m_s: float = 1.0
    beyond_area_m: float = 2.0              # how far beyond the area's edge paths may lead
    tip_radius_m: float = 0.386             # X500 rotor tips (airframe.toml); the harness sets it
    fence_recoveries: int = 2               # failsafe holds a flight resumes from before landing
    obstacles: bool = True                  # forest: RTL (straight line) is unsafe
    replan_s: float = 2.0                   # exploring; the way home is replanned only when blocked
    scan_hz: float = 5.0                    # scans mapped per second (0.2 m apart at 1 m/s)
    pose_hz: float = 10.0                   # ATTITUDE, LOCAL_POSITION_NED (interpolated at scans)
    battery_low: float = 0.15               # PX4's BAT_LOW_THR: below it the vehicle goes home
    battery_critical: float = 0.07          # PX4's BAT_CRIT_THR: below it, it lands where it is
    scan_stale_s: float = 1.0               # no LiDAR scan this long: hold position ...
    scan_lost_s: float = 10.0               # ... and this long: land where it is
    envelope_on_vehicle: bool = False       # preflight put (and read back) the parameters it
                                            # would set: it sets none (froshe gs)
    executor: str = "carrot"                # "carrot": targets flown through, replaced at once;
                                            # "goto": each flown to rest there (MRS's goto), then the next

    @property
    def brake_m(self) -> float:
        """The fence lies this far beyond where setpoints may lead: stopping distance at the
        speed limit plus the rotor tips."""
        return braking_margin_m(self.v_max_m_s, self.a_max_m_s2, self.tip_radius_m)


@dataclass
class MissionRecord:
    vehicle: int
    transitions: list = field(default_factory=list)
    path_length_m: float = 0.0
    explore_path_m: float = 0.0                        # of it, flown while exploring
    mode_time_s: dict = field(default_factory=dict)
    setpoints: dict = field(default_factory=dict)
    scans: dict = field(default_factory=dict)
    failsafes: list = field(default_factory=list)      # (time, mode, PX4's last warning, action)
    pilot: dict = field(default_factory=dict)          # when and in which mode a pilot took over
    outcome: str = ""
    goals: dict = field(default_factory=dict)          # goto executor: why each goal ended
    target_reversals: int = 0                          # new targets behind the vehicle (> 90 deg)


def mission_area(area_latlon, obstacles_latlon, origin: GeoOrigin, config: MissionConfig) -> Area:
    """The mission's area, fence and setpoint region in the map plane of `origin` (the one
    preflight's envelope and the flight both use)."""
    return Area(to_plane(area_latlon, origin), [to_plane(o, origin) for o in obstacles_latlon],
                config.beyond_area_m, config.brake_m)

