"""The cascade's laws against hand-computed cases (PX4 AttitudeControl, RateControl,
PositionControl, ControlAllocator status, FunctionMotors thrust model, gz ESC outputs and the
hover thrust estimator)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from froshe_flight.clock import SimClock
from froshe_flight.fly import new_flight, takeoff
from froshe_flight.frames import G_M_S2, quat_from_euler
from froshe_flight.px4.control.attitude_control import AttitudeController
from froshe_flight.px4.control.control_allocation import ControlAllocator
from froshe_flight.px4.control.mathlib import LowPassFilter2p
from froshe_flight.px4.control.position_control import PositionController
from froshe_flight.px4.control.rate_control import RateController
from froshe_flight.px4.flight_controller import thrust_to_command
from froshe_flight.px4.params import Params
from froshe_flight.msg import Setpoint
from froshe_flight.sim.airframe import load_airframe
from froshe_flight.vehicle import Vehicle

NAN = math.nan


# --- AttitudeControl ---------------------------------------------------------------------
def test_yaw_gain_is_divided_by_the_yaw_weight():
    # level, 10 deg yaw error: the weighted setpoint is 4 deg of yaw (MC_YAW_WEIGHT 0.4), the
    # error 2 sin(2 deg) = 0.069799, and the yaw rate 0.069799 * MC_YAW_P / 0.4 = 0.48859 rad/s
    att = AttitudeController(Params())
    r = att.update((1.0, 0.0, 0.0, 0.0), quat_from_euler(0.0, 0.0, math.radians(10.0)))
    assert r[0] == pytest.approx(0.0, abs=1e-12) and r[1] == pytest.approx(0.0, abs=1e-12)
    assert r[2] == pytest.approx(2 * math.sin(math.radians(2.0)) * 2.8 / 0.4, rel=1e-9)
    assert r[2] == pytest.approx(0.48859, abs=1e-5)


def test_yaw_rate_feed_forward_is_the_world_z_axis_in_body():
    # at 20 deg roll, no attitude error: 1 rad/s about NED down is (0, sin 20, cos 20) in body
    q = quat_from_euler(math.radians(20.0), 0.0, math.radians(30.0))
    r = AttitudeController(Params()).update(q, q, yaw_rate_ff=1.0)
    assert r == pytest.approx([0.0, 0.34202, 0.93969], abs=1e-5)


# --- RateControl --------------------------------------------------------------------------
def test_rate_k_and_feed_forward():
    p = Params(overrides={"MC_ROLLRATE_K": 2.0, "MC_ROLLRATE_FF": 0.1})
    rc = RateController(p, 0.004)
    out = rc.update([1.0, 0.0, 0.0], (0.5, 0.0, 0.0), landed=False)
    # K * P * err + FF * sp = 2 * 0.15 * 0.5 + 0.1 * 1.0 (the integral still 0, no derivative yet)
    assert out[0] == pytest.approx(0.25, abs=1e-12)
    # integral: (1 - (0.5 / 400 deg/s)^2) * K * I * err * dt
    i_factor = 1.0 - (0.5 / math.radians(400.0)) ** 2
    assert rc.integral[0] == pytest.approx(i_factor * 2.0 * 0.2 * 0.5 * 0.004, rel=1e-12)
    assert rc.integral[0] == pytest.approx(7.9590e-4, abs=1e-8)


def test_integrator_frozen_in_the_saturated_direction_only():
    rc = RateController(Params(), 0.004)
    rc.integral[0] = 0.1
    rc.set_saturation([True, False, False], [False, False, False])
    rc.update([1.0, 0.0, 0.0], (0.0, 0.0, 0.0), landed=False)        # deeper into + saturation
    assert rc.integral[0] == 0.1
    rc.update([-1.0, 0.0, 0.0], (0.0, 0.0, 0.0), landed=False)       # out of it: integrates
    assert rc.integral[0] < 0.1


def test_allocator_reports_the_axis_it_could_not_allocate():
    alloc = ControlAllocator(Params(overrides=load_airframe("x500").px4_params()))
    alloc.allocate(0.1, 0.0, 0.0, 0.5)
    assert alloc.saturation_positive == [False] * 3 and alloc.saturation_negative == [False] * 3
    assert max(abs(x) for x in alloc.unallocated) < 1e-9
    u = alloc.allocate(0.1, -0.05, 0.6, 0.8)                          # yaw gives way first
    assert alloc.saturation_positive == [False, False, True]
    assert alloc.saturation_negative == [False, False, False]
    # unallocated thrust = setpoint - B u in the mixer's normalised units (PX4 scales the
    # thrust column of the pseudo-inverse to a largest entry of 1)
    thrust_scale = np.abs(np.linalg.pinv(alloc.effectiveness)[:, 3]).max()
    got = (alloc.effectiveness @ np.array(u))[3] * thrust_scale
    assert alloc.unallocated[3] == pytest.approx(0.8 - got, abs=1e-9)
    assert 0.4 < alloc.unallocated[2] < 0.6 and abs(alloc.unallocated[0]) < 1e-9
    alloc.allocate(-0.05, 0.0, -0.6, 0.8)
    assert alloc.saturation_negative == [False, False, True]


def test_d_term_filter_is_a_30hz_butterworth():
    # unity at DC, 1/sqrt(2) at the cutoff (bilinear with pre-warping, as PX4's LowPassFilter2p)
    f = LowPassFilter2p(250.0, 30.0)
    assert [f.apply(1.0) for _ in range(200)][-1] == pytest.approx(1.0, abs=1e-9)
    f.reset()
    y = [f.apply(math.sin(2 * math.pi * 30.0 * k / 250.0)) for k in range(2500)]
    assert max(y[1500:]) == pytest.approx(1 / math.sqrt(2), abs=0.01)
    # a constant angular acceleration of 10 rad/s^2 gives D = K * D * 10 in the output
    rc = RateController(Params(), 0.004)
    for k in range(250):
        out = rc.update([0.0, 0.0, 0.0], (10.0 * k * 0.004, 0.0, 0.0), landed=True)
    assert rc.rate_dot[0] == pytest.approx(10.0, rel=1e-6)
    assert out[0] == pytest.approx(-0.15 * 10.0 * 0.996 - 0.003 * 10.0, rel=1e-6)


# --- PositionControl ----------------------------------------------------------------------
def _pc():
    return PositionController(Params(), 0.008)                   # MPC_THR_HOVER 0.5


def test_setpoints_go_straight_to_the_p_and_pid():
    pc = _pc()
    q, t, _ = pc.update(Setpoint(position=(1.0, 0.0, 0.0)), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                        landed=False)
    assert pc.vel_sp_total[0] == pytest.approx(0.95)              # MPC_XY_P * 1 m, unslewed
    assert pc.acc_sp[0] == pytest.approx(1.8 * 0.95)               # MPC_XY_VEL_P_ACC * err


def test_horizontal_tracking_anti_windup_under_tilt_saturation():
    # 100 m away: v_sp 12 m/s (MPC_XY_VEL_MAX), acc_sp 1.8 * 12 = 21.6 m/s^2, tilt limited
    # to 45 deg: thrust (0.5, 0, -0.5) produces 0.5 g / 0.5 = 9.80665 m/s^2. The integrator
    # sees 12 - 2 / 1.8 * (21.6 - 9.80665) = -1.10372 m/s instead of +12.
    pc = _pc()
    pc.update(Setpoint(position=(100.0, 0.0, 0.0)), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), False)
    assert pc.thr_sp == pytest.approx([0.5, 0.0, -0.5], abs=1e-9)
    err = 12.0 - 2.0 / 1.8 * (21.6 - G_M_S2)
    assert pc.vel_int[0] == pytest.approx(err * 0.4 * 0.008, rel=1e-9)
    assert pc.vel_int[0] == pytest.approx(-3.5319e-3, abs=1e-7)


def test_vertical_integrator_stops_on_thrust_saturation():
    # 100 m up: v_sp -3 m/s, acc_sp -12 m/s^2 -> thrust 1.112 > MPC_THR_MAX: err_z zeroed
    pc = _pc()
    _, t, _ = pc.update(Setpoint(position=(0.0, 0.0, -100.0)), (0.0, 0.0, 0.0),
                        (0.0, 0.0, 0.0), False)
    assert t == pytest.approx(1.0) and pc.vel_int[2] == 0.0
    # and at the bottom: climbing at 3 m/s with a setpoint 100 m down, err_z 4.5 m/s asks
    # 18 * 0.5 / g - 0.5 = +0.418 (down): held at MPC_THR_MIN 0.12 and err_z > 0 zeroed
    pc = _pc()
    _, t, _ = pc.update(Setpoint(position=(0.0, 0.0, 100.0)), (0.0, 0.0, 0.0),
                        (0.0, 0.0, -3.0), False)
    assert t == pytest.approx(0.12) and pc.vel_int[2] == 0.0


def test_xy_margin_keeps_horizontal_thrust_in_a_saturated_climb():
    # 2 m north, 100 m up: acc (3.42, 0, -12), body z (-0.329292, 0, 0.944225), thrust
    # (0.387742, 0, -1.111829). Vertical is cut to sqrt(1 - 0.3^2) = 0.953939 to keep
    # MPC_THR_XY_MARG 0.3 horizontal: thrust (0.3, 0, -0.953939), collective 1.0
    pc = _pc()
    _, t, _ = pc.update(Setpoint(position=(2.0, 0.0, -100.0)), (0.0, 0.0, 0.0),
                        (0.0, 0.0, 0.0), False)
    assert pc.thr_sp == pytest.approx([0.3, 0.0, -0.953939], abs=1e-6)
    assert t == pytest.approx(1.0, abs=1e-9)


def test_hover_thrust_change_keeps_the_thrust_output():
    # PX4 updateHoverThrust: the vertical integrator absorbs the change, T' = T
    pc = _pc()
    pc.update(Setpoint(position=(0.0, 0.0, -1.0)), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), False)
    a, vi = pc.acc_sp[2], pc.vel_int[2]
    pc.update_hover_thrust(0.7)
    d = pc.vel_int[2] - vi
    assert (a + d) * 0.7 / G_M_S2 - 0.7 == pytest.approx(a * 0.5 / G_M_S2 - 0.5, abs=1e-12)
    assert pc.hover_thrust == 0.7


# --- thrust model and ESC outputs ---------------------------------------------------------
def test_thrust_model_inversion():
    assert thrust_to_command(0.5, 0.0) == 0.5
    assert thrust_to_command(0.5, 1.0) == pytest.approx(math.sqrt(0.5))
    assert thrust_to_command(0.5, 0.5) == pytest.approx((math.sqrt(5.0) - 1.0) / 2.0)  # u^2+u=1
    assert thrust_to_command(0.0, 0.3) == 0.0


def test_gz_esc_outputs_idle_armed_and_stop_disarmed():
    v = Vehicle(SimClock(250))
    assert v._motor_commands(np.array([0.0, 1.0, 0.5, math.nan])) == [150.0, 1000.0, 575.0, 0.0]   # actuator_motors


# --- hover thrust estimator ---------------------------------------------------------------
def test_hover_thrust_estimate_converges_to_the_model_within_2pct_in_10s():
    f = new_flight(seed=4)
    v = f.vehicle
    af = v.airframe
    # true hover thrust in the mixer's units: rotor speed for weight, through the ESC map
    omega = math.sqrt(af.mass_kg * G_M_S2 / (len(af.rotors) * af.kf_n_per_rad2_s2))
    true = (omega - 150.0) / (1000.0 - 150.0)
    assert true == pytest.approx(0.7287, abs=1e-4)
    takeoff(f, 3.0)
    f.run(10.0 - 3.0)                                    # 10 s after take-off's settle began
    hte = v.fc.hover_thrust_estimator
    assert hte.valid
    assert abs(hte.hover_thrust - true) / true < 0.02
    assert v.fc.position_control.hover_thrust == pytest.approx(hte.hover_thrust)


# --- kernels: what they must keep of Python ------------------------------------------------
def test_kernel_hypot_is_pythons_bit_for_bit():
    # the position loop's hypot must round as CPython's math.hypot does, or a run would not
    # reproduce the records made before the loop was compiled
    from froshe_flight.px4.control.mathlib import hypot
    rng = np.random.default_rng(3)
    x = rng.standard_normal(20000) * 10.0 ** rng.uniform(-300, 300, 20000)
    y = rng.standard_normal(20000) * 10.0 ** rng.uniform(-300, 300, 20000)
    pairs = list(zip(x.tolist(), y.tolist())) + [
        (0.0, 0.0), (-0.0, 3.0), (5e-324, 0.0), (1e-310, 3e-311), (math.inf, NAN),
        (NAN, 1.0), (1e308, 1e308), (3.0, 4.0)]
    bad = [(a, b) for a, b in pairs
           if not (hypot(a, b) == math.hypot(a, b) or math.isnan(hypot(a, b)) and
                   math.isnan(math.hypot(a, b)))]
    assert bad == []


def test_a_gain_set_in_flight_reaches_the_cached_gains():
    # PARAM_SET between two steps: the next step flies on the new value (parameter_update)
    p = Params()
    rc = RateController(p, 0.004)
    out = rc.update([1.0, 0.0, 0.0], (0.0, 0.0, 0.0), landed=True)
    assert out[0] == pytest.approx(0.15, abs=1e-12)                 # MC_ROLLRATE_P * 1 rad/s
    p.set("MC_ROLLRATE_P", 0.3)
    out = rc.update([1.0, 0.0, 0.0], (0.0, 0.0, 0.0), landed=True)
    assert out[0] == pytest.approx(0.3, abs=1e-12)
    pc = PositionController(p, 0.008)
    pc.update(Setpoint(position=(1.0, 0.0, 0.0)), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), False)
    assert pc.vel_sp_total[0] == pytest.approx(0.95)
    p.set("MPC_XY_P", 0.5)
    pc.update(Setpoint(position=(1.0, 0.0, 0.0)), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), False)
    assert pc.vel_sp_total[0] == pytest.approx(0.5)
