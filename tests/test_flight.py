"""The flight core flies on its own estimate: numbers on the truth track, default noise."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString

from froshe_flight.msg import Setpoint
from froshe_flight.fly import fly_pattern, new_flight, takeoff
from froshe_flight.track import COLUMNS, columns
from missions.planner import TrajectoryFollower

NAN = math.nan


AIRFRAMES = pytest.mark.parametrize("airframe", ["x500", "f550"])


@AIRFRAMES
def test_hover_at_2m_for_30s(airframe):
    _, s = fly_pattern("hover", airframe=airframe, seed=1)
    assert s["airframe"] == airframe
    assert s["hover"]["horizontal_rms_m"] <= 0.15
    assert s["hover"]["vertical_rms_m"] <= 0.10


@AIRFRAMES
def test_ekf_over_a_10m_square_at_2m_s(airframe):
    flight, s = fly_pattern("square", airframe=airframe, seed=3)
    t0, t1 = flight.phases["square"]
    assert t1 - t0 >= 60.0
    sq = s["square"]
    assert sq["ekf_position_rms_m"] <= 0.3
    assert sq["ekf_velocity_rms_m_s"] <= 0.2
    assert sq["ekf_attitude_rms_deg"] <= 2.0
    # it really flew the square: the track spans 10 m in north and east
    track = flight.recorder.array()
    p = columns(track, "true_n_m", "true_e_m")
    assert np.ptp(p[:, 0]) > 9.5 and np.ptp(p[:, 1]) > 9.5


def test_gps_outage_of_5s_then_recovery_within_5s():
    f = new_flight(seed=5)
    v = f.vehicle
    takeoff(f, 2.0)
    n0, e0, d0 = v.fc.setpoint.position
    v.fc.setpoint = Setpoint(position=(n0 + 10.0, e0, d0), yaw=v.fc.setpoint.yaw)
    f.run(1.0)
    v.params.set("SIM_GPS_BLOCK", 1)
    lowest = []
    f.run(5.0, lambda: lowest.append(v.dyn.height_agl_m()))
    assert min(lowest) > 1.0                                  # stayed airborne
    assert all(math.isfinite(x) for x in (*v.ekf.p, *v.ekf.v, *v.ekf.q))
    assert not v.ekf.status.gps_fusing
    v.params.set("SIM_GPS_BLOCK", 0)
    f.run(5.0)
    assert v.ekf.status.gps_fusing
    err = np.subtract(v.ekf.p, v.truth_position_ned())
    assert np.linalg.norm(err) < 0.3
    assert np.linalg.norm(np.subtract(v.ekf.v, v.truth_velocity_ned())) < 0.2


@AIRFRAMES
def test_10m_horizontal_step(airframe):
    flight, s = fly_pattern("step", airframe=airframe, seed=2)
    step = s["step"]
    assert step["settle_time_s"] <= 10.0
    assert step["overshoot_pct"] <= 10.0
    assert step["max_horizontal_speed_m_s"] <= 1.1 * flight.vehicle.params["MPC_XY_VEL_MAX"]


def test_ten_minutes_of_random_setpoints_in_a_40m_box():
    f = new_flight(seed=11)
    v = f.vehicle
    takeoff(f, 3.0)
    rng = np.random.default_rng(11)
    ground = v.fc.ground_down_m
    worst = {"agl": math.inf, "u_min": math.inf, "u_max": -math.inf, "finite": True}

    def check():
        u = v.fc.rotor_thrust
        worst["u_min"] = min(worst["u_min"], min(u))
        worst["u_max"] = max(worst["u_max"], max(u))
        worst["agl"] = min(worst["agl"], v.dyn.height_agl_m())
        if not (math.isfinite(v.ekf.p[0]) and math.isfinite(v.dyn.height_agl_m())):
            worst["finite"] = False

    elapsed = 0.0
    while elapsed < 600.0:
        n, e = rng.uniform(-20.0, 20.0, 2)
        v.fc.setpoint = Setpoint(position=(n, e, ground - rng.uniform(1.0, 10.0)),
                              yaw=rng.uniform(-math.pi, math.pi))
        hold = float(rng.uniform(4.0, 12.0))
        f.run(hold, check)
        elapsed += hold
    assert worst["finite"]
    assert worst["agl"] > 0.5                    # never struck the ground (CG 0.2 m above feet)
    assert 0.0 <= worst["u_min"] and worst["u_max"] <= 1.0
    idle, top = v.params["SIM_GZ_EC_MIN1"], v.params["SIM_GZ_EC_MAX1"]
    assert all(idle <= c <= top for c in v.dyn.motor_commands())     # armed: ESC range, rad/s


def _short_track(seed):
    f = new_flight(seed=seed)
    takeoff(f, 2.0)
    f.run(3.0)
    return f.recorder.array()


def test_same_seed_same_track_bit_for_bit_other_seed_differs():
    a, b, c = _short_track(7), _short_track(7), _short_track(8)
    assert a.shape == b.shape and np.array_equal(a, b, equal_nan=True)
    n = min(len(a), len(c))
    assert not np.array_equal(a[:n, 10:13], c[:n, 10:13])


def test_track_keeps_one_frame_and_takeoff_is_above_home_on_the_estimate():
    """The EKF origin is set ~10.6 s in (GPS aiding starts): the truth, kept in the estimate's
    frame, must not jump there (it jumped 0.19 m when recorded in whichever frame was current).
    The climb is flown on the estimate from home, as PX4's MIS_TAKEOFF_ALT: the true climb
    differs by the estimate's height error at arming."""
    flight, s = fly_pattern("hover", seed=0)
    track = flight.recorder.array()
    armed = np.nonzero(track[:, COLUMNS.index("armed")] > 0)[0][0]
    truth = columns(track[:armed + 1], "true_n_m", "true_e_m", "true_d_m")
    assert flight.vehicle.ekf.origin is not None and track[armed, 0] > 10.0
    assert np.abs(np.diff(truth, axis=0)).max() < 0.01             # at rest, one frame
    tk = s["takeoff"]
    assert tk["height_above_home_m"] == pytest.approx(2.0, abs=0.05)
    assert abs(tk["height_error_at_arming_m"]) > 0.05                # seed 0: 0.06 m off
    # what is left is the estimate's height drift during the climb (baro and GPS biases,
    # Gauss-Markov): seed 0 0.08 m
    assert tk["true_climb_m"] == pytest.approx(tk["height_above_home_m"] + tk["height_error_at_arming_m"],
                                               abs=0.12)


def _fly_carrot(feed_forward: bool, seed: int = 3):
    """The mission's carrot (1 m/s, 1 m/s^2, the forest's limits) round a path of 90 deg and
    sharper corners at 20 Hz, as the mission streams it: the truth's largest distance from the
    path and largest lead ahead of the carrot along its motion."""
    f = new_flight(seed=seed)
    v = f.vehicle
    takeoff(f, 2.0)
    n0, e0, d0 = v.fc.setpoint.position
    yaw = v.fc.setpoint.yaw
    path = np.array([(0, 0), (8, 0), (8, 4), (2, 6), (6, 10), (6, 2)], dtype=float) + (n0, e0)
    carrot = TrajectoryFollower(1.0, 1.0)
    carrot.set_path(path, keep_speed=False)
    per = f.sim.clock.ticks(0.05)
    truth, sps = [], []
    while not carrot.finished:
        (x, y), (vx, vy), (ax, ay) = carrot.step(0.05)
        acc = (ax, ay, 0.0) if feed_forward else (NAN, NAN, NAN)
        v.fc.setpoint = Setpoint(position=(x, y, d0), velocity=(vx, vy, 0.0), acceleration=acc, yaw=yaw)
        for _ in range(per):
            f.sim.step()
            truth.append(v.truth_position_ned()[:2])
            sps.append((x, y, vx, vy))
    p, sp = np.array(truth), np.array(sps)
    off_path = shapely.distance(LineString(path), shapely.points(p))
    speed = np.hypot(sp[:, 2], sp[:, 3])
    moving = speed > 1e-6
    lead = np.einsum("ij,ij->i", (p - sp[:, :2])[moving], sp[moving, 2:]) / speed[moving]
    return off_path.max(), lead.max()


def test_carrot_acceleration_feed_forward_brakes_the_vehicle_with_the_carrot():
    """PX4's position loop adds the setpoint's acceleration: with it the vehicle slows for a
    corner with the carrot instead of running ahead until its error builds up (seed 3: lead
    0.28 -> 0.14 m, off the path 0.49 -> 0.38 m). The mission plans from its last setpoint,
    so a lead is not reset by the next plan: it is what the planner's clearance must hold."""
    off_without, lead_without = _fly_carrot(False)
    off_with, lead_with = _fly_carrot(True)
    assert lead_with <= 0.18 and lead_with < 0.6 * lead_without
    assert off_with <= 0.42 and off_with < 0.85 * off_without
