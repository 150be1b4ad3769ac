"""The auto modes' jerk-limited trajectory generator against hand-computed figures (PX4
VelocitySmoothing / PositionSmoothing / TrajMath with PX4's defaults: MPC_JERK_AUTO 4 m/s^3,
MPC_ACC_HOR 3 m/s^2, MPC_XY_CRUISE 5 m/s, NAV_ACC_RAD 2 m, MPC_XY_TRAJ_P 0.5)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from froshe_flight.px4.modes import Px4Mode
from froshe_flight.px4.motion_planning import (JerkLimitedAxis, Limits, PositionSmoothing,
                                               corner_speed, max_speed_from_distance,
                                               rest_to_rest_time)
from froshe_flight.px4.motion_planning import synchronise as mp_synchronise
from froshe_flight.px4.navigator import Navigator
from froshe_flight.px4.params import Params

DT = 0.02                       # the position-control rate the navigator runs at (50 Hz)
J, A, V = 4.0, 3.0, 5.0


def _limits(**kw) -> Limits:
    d = dict(jerk=J, accel_xy=A, vel_xy=12.0, cruise=V, acceptance_m=2.0, alt_acceptance_m=0.8,
             corner_gain=0.5, max_error_xy=2.0, max_error_z=1.0)
    d.update(kw)
    return Limits(**d)


def _generator(start=(0.0, 0.0, -2.0), z_accel=3.0, z_vel=1.5) -> PositionSmoothing:
    ps = PositionSmoothing(_limits())
    ps.set_vertical(z_accel, z_vel)
    ps.reset((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), start)
    return ps


def _fly(ps, waypoints, seconds):
    """Run the generator as the navigator does, the vehicle on the trajectory; samples."""
    rows = []
    for k in range(int(round(seconds / DT))):
        sp = ps.update(ps.position, waypoints, dt=DT)
        rows.append(((k + 1) * DT, *sp.position, *sp.velocity, *sp.acceleration, *sp.jerk))
    return np.array(rows)


def test_one_axis_plan_has_the_hand_computed_phases():
    # rest -> 5 m/s: jerk 4 for 0.75 s reaches 3 m/s^2 (2.25 m/s gained in the two jerk
    # phases), 2.75 m/s more at 3 m/s^2 takes 0.9167 s
    ax = JerkLimitedAxis(J, A, 12.0)
    ax.plan(5.0)
    assert (ax.t1, ax.t2, ax.t3) == pytest.approx((0.75, 2.75 / 3.0, 0.75), abs=1e-9)
    # rest -> 1 m/s never reaches the acceleration limit: t1 = t3 = sqrt(dv / J) = 0.5 s
    ax = JerkLimitedAxis(J, A, 12.0)
    ax.plan(1.0)
    assert (ax.t1, ax.t2, ax.t3) == pytest.approx((0.5, 0.0, 0.5), abs=1e-9)
    t = 0.0
    while t < 2.0:
        ax.plan(1.0)
        ax.advance(DT)
        t += DT
    assert ax.v == pytest.approx(1.0, abs=1e-6) and ax.a == pytest.approx(0.0, abs=1e-6)


def test_jerk_acceleration_and_velocity_limits_hold_along_a_3d_goto():
    ps = _generator(start=(0.0, 0.0, 0.0), z_accel=3.0, z_vel=1.5)
    rows = _fly(ps, [(0.0, 0.0, 0.0), (12.0, 17.0, 8.0), (12.0, 17.0, 8.0)], 30.0)
    vel, acc, jerk = rows[:, 4:7], rows[:, 7:10], rows[:, 10:13]
    # per axis, as PX4 limits them (VelocitySmoothing per axis)
    assert np.abs(jerk).max() <= J + 1e-9
    assert np.abs(acc[:, :2]).max() <= A + 1e-9 and np.abs(acc[:, 2]).max() <= 3.0 + 1e-9
    # the vertical speed may pass its limit by what the acceleration left by a synchronised
    # (stretched) plan carries at full jerk, a^2 / 2J: PX4's VelocitySmoothing does the same
    assert np.abs(vel[:, 2]).max() <= 1.5 * 1.005
    assert np.linalg.norm(vel[:, :2], axis=1).max() <= V + 1e-6
    # the acceleration changes at most J per sample period between samples (50 Hz)
    assert (np.abs(np.diff(acc, axis=0)) / DT).max() <= J + 1e-6
    # and the limits are used, not undershot: full jerk, full acceleration on the long axis
    assert np.abs(jerk).max() == pytest.approx(J) and np.abs(acc[:, 1]).max() == pytest.approx(A)
    assert rows[-1, 1:4] == pytest.approx((12.0, 17.0, 8.0), abs=1e-3)


def test_10_m_goto_against_the_closed_form_minimum_time():
    # closed form: the peak speed v solves v^2 + v A^2/J - A d = 0 -> 4.467 m/s (< cruise),
    # T = 2 (v/A + A/J) = 4.478 s for 10 m
    v = 0.5 * (-A * A / J + math.sqrt((A * A / J) ** 2 + 4 * A * 10.0))
    assert v == pytest.approx(4.4665, abs=1e-3)
    assert rest_to_rest_time(10.0, J, A, V) == pytest.approx(2 * (v / A + A / J), abs=1e-9)
    assert rest_to_rest_time(10.0, J, A, V) == pytest.approx(4.478, abs=1e-3)
    # reaching cruise: 30 m = 2 x 6.04 m of ramps + 17.9 m at 5 m/s -> 8.41 s
    assert rest_to_rest_time(30.0, J, A, V) == pytest.approx(2 * (V / A + A / J) + (30 - 2 * V / 2 * (V / A + A / J)) / V)
    ps = _generator()
    rows = _fly(ps, [(0.0, 0.0, -2.0), (10.0, 0.0, -2.0), (10.0, 0.0, -2.0)], 15.0)
    t, x, vx, ax = rows[:, 0], rows[:, 1], rows[:, 4], rows[:, 7]
    # it starts as the time-optimal profile does: a = J t up to A
    assert ax[np.searchsorted(t, 0.5 - 1e-9)] == pytest.approx(J * 0.5, abs=1e-6)
    assert ax.max() == pytest.approx(A)
    # PX4 brakes on max_speed_from_distance, which keeps 2 A / J in hand: no faster than the
    # closed form, inside 0.5 m of the target less than 1 s after it, and converging
    t_half_m = t[np.argmax(10.0 - x < 0.5)]
    assert rest_to_rest_time(10.0, J, A, V) < t_half_m < rest_to_rest_time(10.0, J, A, V) + 1.0
    assert vx.max() < v and x.max() <= 10.0 + 1e-6 and x[-1] == pytest.approx(10.0, abs=0.01)


def test_synchronised_axes_arrive_together():
    # a velocity step to (5, 1, 0.5) m/s: alone, north needs 0.75 + 0.9167 + 0.75 = 2.417 s,
    # east 2 sqrt(1 / J) = 1 s, down 2 sqrt(0.5 / J) = 0.707 s; synchronised, all take 2.417 s
    axes = [JerkLimitedAxis(J, A, 12.0) for _ in range(3)]
    for ax, v in zip(axes, (5.0, 1.0, 0.5)):
        ax.plan(v)
    assert [ax.total_time for ax in axes] == pytest.approx([2.4167, 1.0, 0.7071], abs=1e-4)
    mp_synchronise(axes)
    assert [ax.total_time for ax in axes] == pytest.approx([2.4167] * 3, abs=1e-4)
    samples = []
    for k in range(int(2.5 / DT)):
        for ax in axes:
            ax.advance(DT)
        samples.append([ax.v for ax in axes])
    v = np.array(samples)
    done = [(k + 1) * DT for k in (np.argmax(np.abs(v[:, i] - (5.0, 1.0, 0.5)[i]) < 1e-6)
                                   for i in range(3))]
    assert max(done) - min(done) <= DT + 1e-9 and done[0] == pytest.approx(2.42, abs=DT)
    assert np.abs(np.diff(v, axis=0)).max() / DT <= A + 1e-9
    # a goto: north (10 m), east (4 m) and down (3 m) are there within 0.1 s of each other
    target, start = (10.0, 4.0, -5.0), (0.0, 0.0, -2.0)
    rows = _fly(_generator(start), [start, target, target], 15.0)
    arrivals = [rows[np.argmax(np.abs(rows[:, 1 + i] - target[i])
                               < 0.01 * abs(target[i] - start[i])), 0] for i in range(3)]
    assert max(arrivals) - min(arrivals) < 0.1, arrivals


def test_corner_speed_at_a_90_degree_turn_is_px4s():
    # v = sqrt(MPC_XY_TRAJ_P * MPC_ACC_HOR * NAV_ACC_RAD * tan(90 deg / 2)) = sqrt(3)
    assert corner_speed(math.pi / 2, 0.5 * A, 2.0) == pytest.approx(math.sqrt(3.0))
    # 2 m before the corner the set-point speed still has to come down to it within the
    # acceleration and jerk limits: v^2 + (4 A^2 / J) v = 2 A d + v_corner^2 -> 1.4372 m/s
    ps = _generator(start=(18.0, 0.0, -2.0))
    turn = [(0.0, 0.0, -2.0), (20.0, 0.0, -2.0), (20.0, 20.0, -2.0)]
    stop = [(0.0, 0.0, -2.0), (20.0, 0.0, -2.0), (20.0, 0.0, -2.0)]
    expected = 0.5 * (-9.0 + math.sqrt(81.0 + 4.0 * (2 * A * 2.0 + 3.0)))
    assert ps.max_xy_speed(turn) == pytest.approx(expected, abs=1e-9)
    assert expected == pytest.approx(1.4372, abs=1e-4)
    assert ps.max_xy_speed(stop) == pytest.approx(max_speed_from_distance(J, A, 2.0, 0.0))
    # flown from rest 20 m before the corner: through the acceptance circle at about that
    # speed (the smoothing lags the set-point a little), faster than when stopping there
    speeds = {}
    for name, wps in (("turn", turn), ("stop", stop)):
        ps = _generator()
        for _ in range(2000):
            sp = ps.update(ps.position, wps, dt=DT)
            if math.hypot(sp.position[0] - 20.0, sp.position[1]) < 2.0:
                break
        speeds[name] = math.hypot(*sp.velocity[:2])
    assert speeds["turn"] == pytest.approx(expected, abs=0.15)
    assert speeds["stop"] == pytest.approx(max_speed_from_distance(J, A, 2.0, 0.0), abs=0.15)
    assert speeds["turn"] > speeds["stop"] + 0.2


def _navigator(mode, target, start=(0.0, 0.0, -5.0), **params) -> Navigator:
    nav = Navigator(Params(overrides=params), DT)
    nav.enter(mode, start, 0.0, (0.0, 0.0, 0.0), target)
    return nav


def test_takeoff_ramps_at_tko_speed_over_ramp_time_below_land_alt1():
    # FlightTaskAuto: below MPC_LAND_ALT1 the climb is limited to MPC_TKO_SPEED 1.5 m/s,
    # at MPC_TKO_SPEED / MPC_TKO_RAMP_T = 0.5 m/s^2
    nav = _navigator(Px4Mode.AUTO_TAKEOFF, (0.0, 0.0, -5.0), start=(0.0, 0.0, 0.0))
    pos, acc, vel = [0.0, 0.0, 0.0], [], []
    for _ in range(int(10 / DT)):
        sp = nav.update(tuple(pos))
        pos[2] += sp.velocity[2] * DT                    # a vehicle on the trajectory
        acc.append(sp.acceleration[2])
        vel.append(sp.velocity[2])
    assert max(-a for a in acc) == pytest.approx(0.5, abs=1e-6)
    assert min(vel) == pytest.approx(-1.5, abs=1e-3)
    assert pos[2] == pytest.approx(-5.0, abs=0.05)


@pytest.mark.parametrize("height, speed", [(3.0, 0.7), (7.5, 1.1), (15.0, 1.5)])
def test_land_descends_at_the_px4_land_speed_for_its_height(height, speed):
    # MPC_LAND_SPEED 0.7 below MPC_LAND_ALT2 (5 m), MPC_Z_VEL_MAX_DN 1.5 above ALT1 (10 m)
    nav = _navigator(Px4Mode.AUTO_LAND, None, start=(1.0, 2.0, -height))
    for _ in range(int(3 / DT)):
        sp = nav.update((1.0, 2.0, -height))
    assert math.isnan(sp.position[2]) and sp.position[:2] == pytest.approx((1.0, 2.0))
    assert sp.velocity[2] == pytest.approx(speed, abs=1e-6)


def test_auto_yaw_is_slewed_at_mpc_yawrauto_max():
    nav = _navigator(Px4Mode.AUTO_LOITER, (0.0, 0.0, -5.0))
    nav.yaw = math.pi / 2
    yaws = [nav.update((0.0, 0.0, -5.0)).yaw for _ in range(int(2 / DT))]
    # 90 deg at 60 deg/s: 1.5 s
    assert math.degrees(yaws[int(1.0 / DT) - 1]) == pytest.approx(60.0, abs=1e-6)
    assert np.argmax(np.isclose(yaws, math.pi / 2)) * DT == pytest.approx(1.5 - DT, abs=1e-9)
