"""Scripted flights (`froshe fly`): take off, fly a pattern on the estimate, land; measure.

The flight phases here drive the vehicle's setpoint directly, as an offboard computer would;
the autopilot's commander (modes, arming checks, failsafes) sits on top of the same Vehicle
for MAVLink clients. With a log folder the vehicle's emulated PX4 runs beside the script
only to arm, disarm, keep the battery and write its ULog (in Offboard: the setpoints come
from outside its navigator); its commander never takes over the setpoint.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pathlib import Path

from froshe_flight.clock import SimClock
from froshe_flight.msg import NAN, Setpoint
from froshe_flight.settings import load_settings
from froshe_flight.track import COLUMNS, TrackRecorder, angle_error, columns, rms
from froshe_flight.vehicle import DEFAULT_HOME, Simulation, Vehicle

PATTERNS = ("hover", "step", "square")
COL_ARMED, COL_AGL = COLUMNS.index("armed"), COLUMNS.index("height_agl_m")
COL_MOTOR_MIN, COL_MOTOR_MAX = COLUMNS.index("motor_min"), COLUMNS.index("motor_max")


class FlightError(RuntimeError):
    """A scripted flight could not proceed (estimator never converged, never reached a target)."""


@dataclass
class Flight:
    sim: Simulation
    vehicle: Vehicle
    recorder: TrackRecorder
    phases: dict[str, tuple[float, float]] = field(default_factory=dict)   # name -> (t0, t1)
    autopilot: object | None = None           # the emulated PX4 that logs the flight, if any

    def after_tick(self) -> None:
        self.recorder()
        ap = self.autopilot
        if ap is not None:
            if self.sim.clock.tick % ap.fc.rates.position_control == 0:
                ap.commander.update_battery()
            ap.publish()

    def run(self, seconds: float, each_tick=None) -> None:
        def tick():
            self.after_tick()
            if each_tick is not None:
                each_tick()
        self.sim.run(seconds, tick)

    def arm(self) -> None:
        if self.autopilot is not None:
            self.autopilot.commander.arm(force=True)   # the script has checked the estimate
        else:
            self.vehicle.fc.arm()

    def disarm(self) -> None:
        if self.autopilot is not None:
            self.autopilot.commander.disarm(force=True, reason="Disarmed by the script: landed")
        else:
            self.vehicle.fc.disarm()

    def close(self) -> None:
        if self.autopilot is not None:
            self.autopilot.close()

    def phase(self, name: str, seconds: float, each_tick=None) -> None:
        t0 = self.sim.clock.time_s
        self.run(seconds, each_tick)
        self.phases[name] = (t0, self.sim.clock.time_s)


def new_flight(airframe: str = "x500", seed: int = 0, settings: dict | None = None,
               home=DEFAULT_HOME, log_dir: Path | None = None) -> Flight:
    settings = settings or load_settings()
    clock = SimClock(int(settings["rates_hz"]["physics"]))
    vehicle = Vehicle(clock, airframe, home=home, seed=seed, settings=settings)
    sim = Simulation(clock, [vehicle])
    every = clock.divider(settings["rates_hz"]["track"], "rates_hz.track")
    autopilot = None
    if log_dir is not None:
        from froshe_flight.px4.autopilot import Autopilot
        from froshe_flight.px4.modes import Px4Mode
        autopilot = Autopilot(vehicle.fc, log_dir=log_dir)
        autopilot.commander.mode = Px4Mode.OFFBOARD
    return Flight(sim, vehicle, TrackRecorder(vehicle, every), autopilot=autopilot)


def takeoff(f: Flight, altitude_m: float, timeout_s: float = 60.0) -> None:
    """Wait for the estimator, arm, climb to `altitude_m` above home and settle.

    Home is where the estimate puts the vehicle at arming, and the climb is flown on the
    estimate, as PX4 takes off to home + MIS_TAKEOFF_ALT: the true climb differs from
    `altitude_m` by the estimate's height error at arming (summarised as "takeoff").
    """
    v = f.vehicle
    t0 = f.sim.clock.time_s
    while not v.ekf.status.converged:
        if f.sim.clock.time_s - t0 > timeout_s:
            raise FlightError(f"estimator did not converge within {timeout_s} s: {v.ekf.status}")
        f.run(0.1)
    f.arm()
    target_d = v.fc.ground_down_m - altitude_m
    v.fc.setpoint = Setpoint(position=(v.ekf.p[0], v.ekf.p[1], target_d), yaw=v.ekf.euler[2])
    t0 = f.sim.clock.time_s
    while abs(v.ekf.p[2] - target_d) > 0.05 or abs(v.ekf.v[2]) > 0.1:
        if f.sim.clock.time_s - t0 > timeout_s:
            raise FlightError(f"did not reach {altitude_m} m within {timeout_s} s")
        f.run(0.1)
    f.phase("settle", 3.0)


def land(f: Flight, timeout_s: float = 60.0) -> None:
    """Descend at MPC_LAND_SPEED holding position; disarm once on the ground for 1 s."""
    v = f.vehicle
    sp = v.fc.setpoint
    speed = v.params["MPC_LAND_SPEED"]
    v.fc.setpoint = Setpoint(position=(sp.position[0], sp.position[1], NAN),
                          velocity=(0.0, 0.0, speed), yaw=sp.yaw)
    t0 = f.sim.clock.time_s
    still_since = None
    while True:
        f.run(0.1)
        t = f.sim.clock.time_s
        on_ground = v.ekf.p[2] > v.fc.ground_down_m - 0.3 and abs(v.ekf.v[2]) < 0.1
        still_since = (still_since or t) if on_ground else None
        if still_since is not None and t - still_since >= 1.0:
            break
        if t - t0 > timeout_s:
            raise FlightError(f"did not land within {timeout_s} s")
    f.disarm()
    f.phase("landed", 1.0)


def follow_path(f: Flight, waypoints: list[tuple[float, float]], speed_m_s: float,
                down_m: float) -> None:
    """Move a reference point along a polyline at constant speed (position + velocity ff)."""
    v = f.vehicle
    yaw = v.fc.setpoint.yaw
    dt = f.sim.clock.dt_s
    for (n0, e0), (n1, e1) in zip(waypoints, waypoints[1:]):
        length = math.hypot(n1 - n0, e1 - e0)
        un, ue = (n1 - n0) / length, (e1 - e0) / length
        steps = f.sim.clock.ticks(length / speed_m_s)
        for k in range(steps):
            s = (k + 1) * dt * speed_m_s
            v.fc.setpoint = Setpoint(position=(n0 + un * s, e0 + ue * s, down_m),
                                  velocity=(un * speed_m_s, ue * speed_m_s, 0.0), yaw=yaw)
            f.sim.step()
            f.after_tick()
    v.fc.setpoint = Setpoint(position=(waypoints[-1][0], waypoints[-1][1], down_m), yaw=yaw)


def fly_pattern(pattern: str, airframe: str = "x500", seed: int = 0, altitude_m: float = 2.0,
                settings: dict | None = None, log_dir: Path | None = None) -> tuple[Flight, dict]:
    """Fly one of PATTERNS; returns the flight and its summary figures (and with `log_dir`
    the vehicle's ULog there, closed when the flight ends)."""
    if pattern not in PATTERNS:
        raise ValueError(f"unknown pattern {pattern!r}; choose from {', '.join(PATTERNS)}")
    f = new_flight(airframe, seed, settings, log_dir=log_dir)
    try:
        return f, _fly(f, pattern, altitude_m)
    finally:
        f.close()


def _fly(f: Flight, pattern: str, altitude_m: float) -> dict:
    v = f.vehicle
    takeoff(f, altitude_m)
    n0, e0, d0 = v.fc.setpoint.position
    if pattern == "hover":
        f.phase("hover", 30.0)
    elif pattern == "step":
        v.fc.setpoint = Setpoint(position=(n0 + 10.0, e0, d0), yaw=v.fc.setpoint.yaw)
        f.phase("step", 15.0)
    else:
        t0 = f.sim.clock.time_s
        corners = [(n0, e0), (n0 + 10, e0), (n0 + 10, e0 + 10), (n0, e0 + 10), (n0, e0)]
        for _ in range(3):
            follow_path(f, corners, 2.0, d0)
        f.phases["square"] = (t0, f.sim.clock.time_s)
        f.phase("hold", 2.0)
    land(f)
    return summarize(f, pattern, (n0, e0, d0))


def summarize(f: Flight, pattern: str, start_ned) -> dict:
    track = f.recorder.array()
    t = track[:, 0]
    true_p = columns(track, "true_n_m", "true_e_m", "true_d_m")
    est_p = columns(track, "est_n_m", "est_e_m", "est_d_m")
    true_v = columns(track, "true_vn_m_s", "true_ve_m_s", "true_vd_m_s")
    est_v = columns(track, "est_vn_m_s", "est_ve_m_s", "est_vd_m_s")
    att_err = angle_error(columns(track, "est_roll_rad", "est_pitch_rad", "est_yaw_rad"),
                          columns(track, "true_roll_rad", "true_pitch_rad", "true_yaw_rad"))
    sp = columns(track, "sp_n_m", "sp_e_m", "sp_d_m")
    airborne = (track[:, COL_ARMED] > 0) & (track[:, COL_AGL] > 0.5)
    out: dict = {"pattern": pattern, "airframe": f.vehicle.airframe.name,
                 "sim_time_s": round(f.sim.clock.time_s, 3)}

    def window(name):
        t0, t1 = f.phases[name]
        return (t >= t0) & (t <= t1)

    out["ekf"] = {
        "position_rms_m": rms(np.linalg.norm(est_p[airborne] - true_p[airborne], axis=1)),
        "velocity_rms_m_s": rms(np.linalg.norm(est_v[airborne] - true_v[airborne], axis=1)),
        "attitude_rms_deg": math.degrees(rms(np.linalg.norm(att_err[airborne], axis=1))),
    }
    if pattern in ("hover", "square"):
        w = window(pattern)
        err = true_p[w] - sp[w]
        out[pattern] = {"horizontal_rms_m": rms(np.linalg.norm(err[:, :2], axis=1)),
                        "vertical_rms_m": rms(err[:, 2])}
        if pattern == "square":
            out["square"]["ekf_position_rms_m"] = rms(np.linalg.norm(est_p[w] - true_p[w], axis=1))
            out["square"]["ekf_velocity_rms_m_s"] = rms(np.linalg.norm(est_v[w] - true_v[w], axis=1))
            out["square"]["ekf_attitude_rms_deg"] = math.degrees(rms(np.linalg.norm(att_err[w], axis=1)))
    if pattern == "step":
        w = window("step")
        tw, pw = t[w] - t[w][0], true_p[w]
        target = np.array([start_ned[0] + 10.0, start_ned[1]])
        dist = np.linalg.norm(pw[:, :2] - target, axis=1)
        outside = np.nonzero(dist > 0.2)[0]
        settle = float(tw[outside[-1] + 1]) if len(outside) and outside[-1] + 1 < len(tw) else \
            (float("inf") if len(outside) else 0.0)
        progress = pw[:, 0] - start_ned[0]
        out["step"] = {"settle_time_s": settle,
                       "overshoot_pct": max(0.0, float(progress.max() - 10.0)) * 10.0,
                       "max_horizontal_speed_m_s": float(np.linalg.norm(true_v[w][:, :2], axis=1).max())}
    out["takeoff"] = _takeoff_figures(f, track)
    out["max_motor"] = float(track[:, COL_MOTOR_MAX].max())
    out["min_motor"] = float(track[:, COL_MOTOR_MIN].min())
    return out

def _takeoff_figures(f: Flight, track: np.ndarray) -> dict:
    """Height above home the estimate settled at, the true climb, and the estimate's height
    error at arming that separates the two."""
    true_d, est_d = columns(track, "true_d_m", "est_d_m").T
    armed = np.nonzero(track[:, COL_ARMED] > 0)[0][0]
    t1 = f.phases["settle"][1]
    settle = (track[:, 0] >= t1 - 1.0) & (track[:, 0] <= t1)          # its last second
    return {"height_above_home_m": float(f.vehicle.fc.ground_down_m - est_d[settle].mean()),
            "true_climb_m": float(true_d[armed] - true_d[settle].mean()),
            "height_error_at_arming_m": float(true_d[armed] - est_d[armed])}


def plot_track(f: Flight, path, title: str) -> None:
    """Truth vs estimate vs setpoint in the estimate's frame: plan view, north and east
    against time, and height above home (the estimate at arming, as PX4's home)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    track = f.recorder.array()
    t = track[:, 0]
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    ax = axes[0, 0]
    ax.plot(track[:, 2], track[:, 1], label="truth")
    ax.plot(track[:, 11], track[:, 10], "--", label="estimate")
    ax.plot(track[:, 20], track[:, 19], ":", label="setpoint")
    ax.set_xlabel("east [m]"), ax.set_ylabel("north [m]"), ax.set_aspect("equal", "datalim")
    ax.legend(), ax.set_title("plan view")
    home_d = f.vehicle.fc.ground_down_m
    for ax, (i, sign, offset, name) in zip(
            (axes[0, 1], axes[1, 0], axes[1, 1]),
            ((1, 1, 0.0, "north [m]"), (2, 1, 0.0, "east [m]"), (3, -1, home_d, "height above home [m]\n(home: the estimate at arming)"))):
        ax.plot(t, sign * (track[:, i] - offset), label="truth")
        ax.plot(t, sign * (track[:, i + 9] - offset), "--", label="estimate")
        ax.plot(t, sign * (track[:, i + 18] - offset), ":", label="setpoint")
        ax.set_xlabel("simulated time [s]"), ax.set_ylabel(name), ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
