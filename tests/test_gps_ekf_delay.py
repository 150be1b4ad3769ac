"""Biased, delayed GPS (PX4 gz_bridge's Gauss-Markov error, a 110 ms receiver latency) and the
EKF fusing it on EKF2's delayed horizon; the magnetometer's WMM field and the EKF's
declination table."""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from froshe_flight.clock import SimClock
from froshe_flight.frames import wrap_pi
from froshe_flight.fly import follow_path, new_flight, takeoff
from froshe_flight.px4.declination import declination_deg, declination_rad
from froshe_flight.settings import load_settings
from froshe_flight.sim.magnetic_field import WorldMagneticModel
from froshe_flight.vehicle import DEFAULT_HOME, Vehicle

WMM = WorldMagneticModel(load_settings()["mag"]["wmm_decimal_year"])


def test_gps_error_is_first_order_gauss_markov_with_the_configured_sigma_and_tau():
    s = copy.deepcopy(load_settings())
    s["gps"].update(position_noise_h_m=0.0, position_noise_v_m=0.0, velocity_noise_m_s=0.0)
    v = Vehicle(SimClock(250), seed=3, settings=s)
    lat0, lon0, alt0 = v.dyn.geodetic_rad()
    gps = v.gps
    north, down, vel = [], [], []
    for k in range(1, 20_001):               # 2000 s of fixes at 10 Hz, the vehicle at rest
        t = k * gps.period_us
        gps.measure(v.dyn, t - gps.delay_us - v.clock.dt_us)     # the tick before: not due
        assert gps.sample(t) is None if k == 1 else True
        gps.measure(v.dyn, t - gps.delay_us)
        assert gps.sample(t - 1) is None or k > 1
        fix = gps.sample(t)
        assert fix.time_us == t
        north.append((math.radians(fix.lat_deg) - lat0) * 6378137.0)
        down.append(alt0 - fix.alt_m)
        vel.append(fix.vel_ned_m_s[0])
    north, down, vel = np.array(north), np.array(down), np.array(vel)
    c = s["gps"]
    assert np.std(north) == pytest.approx(c["bias_h_sigma_m"], rel=0.08)
    assert np.std(down) == pytest.approx(c["bias_v_sigma_m"], rel=0.08)
    assert np.std(vel) == pytest.approx(c["vel_bias_sigma_m_s"], rel=0.08)
    lag1 = np.corrcoef(north[:-1], north[1:])[0, 1]
    assert lag1 == pytest.approx(math.exp(-0.1 / c["bias_tau_s"]), abs=0.03)     # 0.857
    lag1v = np.corrcoef(vel[:-1], vel[1:])[0, 1]
    assert lag1v == pytest.approx(math.exp(-0.1 / c["vel_bias_tau_s"]), abs=0.04)  # 0.614


def _square(gps_delay_ms: float | None, speed: float, laps: int, seed: int = 0):
    """Fly the `froshe fly --pattern square` path; per-tick EKF position error, the innovation
    test ratios and, at each fix read, its distance to the truth now and 112 ms before."""
    f = new_flight("x500", seed)
    v = f.vehicle
    if gps_delay_ms is not None:
        v.params["EKF2_GPS_DELAY"] = gps_delay_ms
    takeoff(f, 2.0)
    n0, e0, d0 = v.fc.setpoint.position
    err, ratios, fix_lag = [], [], []
    history: dict[int, tuple] = {}
    st, clock = v.ekf.status, f.sim.clock
    record = f.recorder

    def each_tick():
        record()
        now = clock.time_us
        truth = v.truth_position_ned()
        history[now] = truth
        err.append(math.dist(v.ekf.p, truth))
        ratios.append((st.pos_test_ratio, st.vel_test_ratio, st.hgt_test_ratio, st.mag_test_ratio))
        fix = v.fc.last_gps
        if fix is not None and fix.time_us == now and now - v.gps.delay_us in history:
            p = v.local_origin.to_ned(math.radians(fix.lat_deg), math.radians(fix.lon_deg),
                                      fix.alt_m)
            fix_lag.append((math.dist(p[:2], truth[:2]),
                            math.dist(p[:2], history[now - v.gps.delay_us][:2])))

    f.recorder = each_tick
    corners = [(n0, e0), (n0 + 10, e0), (n0 + 10, e0 + 10), (n0, e0 + 10), (n0, e0)]
    for _ in range(laps):
        follow_path(f, corners, speed, d0)
    return v, np.array(err), np.array(ratios), np.array(fix_lag)


@pytest.fixture(scope="module")
def square():
    return _square(None, 2.0, 3)


def test_ekf_on_biased_delayed_gps_over_the_square(square):
    """EKF2_GPS_DELAY 110 ms against a 112 ms receiver: RMS 0.054 m, p99 0.088 m (seed 0);
    every test ratio far inside its gate, nothing rejected."""
    v, err, ratios, _ = square
    rms, p99 = float(np.sqrt(np.mean(err ** 2))), float(np.percentile(err, 99))
    assert rms < 0.08 and p99 < 0.13, (rms, p99)
    assert ratios.max() < 1.0 and ratios[:, 0].max() > 0.0 and ratios[:, 1].max() > 0.0
    assert np.percentile(ratios[:, :2], 99) < 0.1
    assert v.ekf.status.rejected_gps == 0 and v.ekf.status.rejected_baro == 0


def test_a_fix_describes_the_vehicle_one_delay_ago(square):
    _, _, _, fix_lag = square
    now, then = fix_lag[:, 0], fix_lag[:, 1]
    # 2 m/s x 112 ms = 0.22 m behind the vehicle; within the receiver noise of where it was
    assert np.mean(now) > 0.18 and np.mean(then) < 0.15, (np.mean(now), np.mean(then))


def test_delayed_horizon_fusion_beats_fusing_the_delayed_fix_as_if_current():
    """One lap at 5 m/s: fused on the delayed horizon the position error RMS is 0.078 m; fused
    as if current (EKF2_GPS_DELAY 0) it is 0.73 m, the fix's lag at speed."""
    _, delayed, _, _ = _square(None, 5.0, 1)
    _, naive, naive_ratios, _ = _square(0.0, 5.0, 1)
    rms = lambda e: float(np.sqrt(np.mean(e ** 2)))          # noqa: E731
    assert rms(delayed) < 0.12 and rms(naive) > 0.4 and rms(naive) > 4 * rms(delayed)
    assert naive_ratios[:, 1].max() > 0.2                    # velocity innovations show it


def test_the_ekf_looks_declination_up_from_its_table_not_the_true_field(square):
    v = square[0]
    lat, lon = DEFAULT_HOME[:2]
    assert v.ekf.declination == pytest.approx(declination_rad(lat, lon), abs=1e-6)   # 10 m away
    truth = WMM.declination_rad(lat, lon, DEFAULT_HOME[2])
    assert abs(v.ekf.declination - truth) > math.radians(0.02)  # table, not the simulator's
    assert v.params["EKF2_MAG_DECL"] == pytest.approx(math.degrees(v.ekf.declination), abs=0.05)
    assert abs(math.degrees(v.truth_euler()[2] - v.ekf.euler[2])) < 1.0


def test_with_decl_type_0_the_ekf_uses_ekf2_mag_decl():
    f = new_flight("x500", 1)
    v = f.vehicle
    v.params["EKF2_DECL_TYPE"] = 0
    v.params["EKF2_MAG_DECL"] = -20.0
    f.sim.run(12.0)
    assert v.ekf.status.gps_fusing and v.ekf.declination == pytest.approx(math.radians(-20.0))
    assert v.params["EKF2_MAG_DECL"] == -20.0
    # heading = magnetic heading + (-20 deg) where the field points 3.5 deg east
    yaw_err = math.degrees(wrap_pi(v.ekf.euler[2] - v.truth_euler()[2]))
    assert yaw_err == pytest.approx(-20.0 - math.degrees(WMM.declination_rad(*DEFAULT_HOME)), abs=1.5)


@pytest.mark.parametrize("lat,lon", [(47.397742, 8.545594), (37.4, -122.1), (-33.9, 151.2),
                                     (35.7, 139.7), (-23.5, -46.6), (64.1, -21.9), (1.3, 103.8)])
def test_declination_table_within_its_accuracy_of_the_model(lat, lon):
    """10-degree table, bilinear: within 1 deg of WMM2025 at these places (measured 0.002-0.68)."""
    assert declination_deg(lat, lon) == pytest.approx(math.degrees(WMM.declination_rad(lat, lon)),
                                                      abs=1.0)


def test_declination_table_hits_the_model_on_grid_nodes_and_interpolates_between():
    for lat, lon in ((40.0, -100.0), (-30.0, 20.0), (50.0, 10.0)):
        assert declination_rad(lat, lon) == pytest.approx(WMM.declination_rad(lat, lon),
                                                          abs=0.6e-4)
    corners = [declination_rad(a, b) for a, b in ((40, 0), (40, 10), (50, 0), (50, 10))]
    assert declination_rad(45.0, 5.0) == pytest.approx(sum(corners) / 4, abs=1e-12)
    assert declination_rad(42.0, 7.0) == pytest.approx(
        0.8 * (0.3 * corners[0] + 0.7 * corners[1]) + 0.2 * (0.3 * corners[2] + 0.7 * corners[3]),
        abs=1e-12)


def test_magnetometer_reads_the_world_model_at_the_vehicle():
    v = Vehicle(SimClock(250), seed=0)
    n, e, d = v.mag.field_ned(v.dyn)
    assert math.hypot(n, e, d) == pytest.approx(0.484, abs=0.003)      # WMM2025, Zurich: 48.4 uT
    assert math.degrees(math.atan2(e, n)) == pytest.approx(3.55, abs=0.05)
    assert math.degrees(math.atan2(d, math.hypot(n, e))) == pytest.approx(63.5, abs=0.1)


def test_same_seed_same_estimate_bit_for_bit():
    runs = []
    for _ in range(2):
        f = new_flight("x500", 7)
        f.sim.run(12.0)
        runs.append((tuple(f.vehicle.ekf.p), tuple(f.vehicle.ekf.v), f.vehicle.ekf.q))
    assert runs[0] == runs[1] and runs[0][0] != (0.0, 0.0, 0.0)
