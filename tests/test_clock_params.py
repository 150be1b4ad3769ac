"""Clock rates, PX4 parameter definitions and simulation settings: values and bad input."""
from __future__ import annotations

import math

import pytest

from froshe_flight.clock import SimClock
from froshe_flight.errors import ConfigError, ParamError, RateError
from froshe_flight.px4.params import Params, load_definitions
from froshe_flight.settings import load_settings


def test_clock_counts_integer_microseconds():
    clock = SimClock(250)
    for _ in range(250):
        clock.advance()
    assert clock.time_us == 1_000_000
    assert clock.time_s == pytest.approx(1.0)
    assert clock.divider(50, "x") == 5


@pytest.mark.parametrize("rate", [0, 7, 300, -10])
def test_rate_that_does_not_divide_physics_rate_is_refused(rate):
    with pytest.raises(RateError, match="does not divide"):
        SimClock(250).divider(rate, "rates_hz.gps")


def test_physics_rate_must_be_whole_microseconds():
    with pytest.raises(RateError):
        SimClock(3)


def test_px4_defaults_and_metadata():
    p = Params()
    assert p["MPC_XY_VEL_MAX"] == 12.0
    assert p["MPC_Z_VEL_MAX_DN"] == 1.5
    assert p["EKF2_REQ_NSATS"] == 6 and isinstance(p["EKF2_REQ_NSATS"], int)
    d = p.definition("MPC_TILTMAX_AIR")
    assert (d.unit, d.min, d.max) == ("deg", 20, 89)
    assert all(len(name) <= 16 for name in p)


def test_definitions_are_px4_and_multicopter_airframes_set_rc_mc_defaults():
    """PX4's definition defaults in params.toml (navigator, RTL, land detector, commander,
    battery), open ranges where PX4 has no bound; the x500 and f550 set what PX4's
    rc.mc_defaults and their packs set, over them."""
    from froshe_flight.sim.airframe import load_airframe
    p = Params()
    assert (p["NAV_ACC_RAD"], p["RTL_RETURN_ALT"], p["RTL_DESCEND_ALT"]) == (10.0, 60.0, 30.0)
    assert (p["LNDMC_Z_VEL_MAX"], p["COM_ARM_WO_GPS"], p["BAT1_N_CELLS"]) == (0.25, 1, 0)
    assert (p["BAT1_CAPACITY"], p["BAT1_R_INTERNAL"], p["BAT1_V_CHARGED"]) == (-1.0, -1.0, 4.05)
    assert p.definition("RTL_RETURN_ALT").max == math.inf
    assert p.definition("MPC_THR_MIN").max == 0.5
    assert (p.definition("MPC_MAN_TILT_MAX").min, p.definition("MPC_MAN_TILT_MAX").max) == (1, 70)
    p.set("RTL_RETURN_ALT", 500.0)                  # no PX4 maximum
    with pytest.raises(ParamError, match="float32"):
        p.set("RTL_RETURN_ALT", 1e39)
    for name in ("x500", "f550"):
        af = Params(overrides=load_airframe(name).px4_params())
        assert (af["NAV_ACC_RAD"], af["RTL_RETURN_ALT"], af["RTL_DESCEND_ALT"]) == (2.0, 30.0, 10.0)
        assert (af["BAT1_N_CELLS"], af["BAT1_CAPACITY"], af["BAT1_R_INTERNAL"]) == (4, 5000.0, 0.005)


def test_unknown_parameter_and_out_of_range_value_are_clear_errors():
    p = Params()
    with pytest.raises(ParamError, match="unknown parameter 'MPC_BOGUS'"):
        p.set("MPC_BOGUS", 1.0)
    with pytest.raises(ParamError, match="unknown parameter"):
        _ = p["MPC_BOGUS"]
    with pytest.raises(ParamError, match=r"MPC_XY_VEL_MAX: 25.0 outside \[0.0, 20.0\] m/s"):
        p.set("MPC_XY_VEL_MAX", 25.0)
    with pytest.raises(ParamError, match="not finite"):
        p["MPC_XY_P"] = math.nan
    with pytest.raises(ParamError, match="int32"):
        p.set("EKF2_REQ_NSATS", 6.5)
    assert p["MPC_XY_VEL_MAX"] == 12.0                    # nothing changed


def test_malformed_parameter_file_names_file_and_field(tmp_path):
    bad = tmp_path / "params.toml"
    bad.write_text('[MPC_XY_P]\ntype = "float"\ndefault = 0.95\nunit = "1/s"\nmin = 0\n'
                   'description = "x"\n')
    with pytest.raises(ParamError, match=r"params.toml: MPC_XY_P: missing field\(s\) max"):
        load_definitions(bad)
    bad.write_text('[MPC_XY_P]\ntype = "double"\ndefault = 1\nunit = ""\nmin = 0\nmax = 2\n'
                   'description = ""\n')
    with pytest.raises(ParamError, match=r"MPC_XY_P.type: 'double'"):
        load_definitions(bad)
    bad.write_text("[MPC_XY_P\n")
    with pytest.raises(ParamError, match="cannot read parameter file"):
        load_definitions(bad)
    bad.write_text('[MPC_XY_P]\ntype = "float"\ndefault = 5\nunit = ""\nmin = 0\nmax = 2\n'
                   'description = ""\n')
    with pytest.raises(ParamError, match="default"):
        load_definitions(bad)


def test_settings_override_and_errors(tmp_path):
    s = load_settings(overrides={"gps": {"position_noise_h_m": 0.5}})
    assert s["gps"]["position_noise_h_m"] == 0.5 and s["rates_hz"]["physics"] == 250
    f = tmp_path / "sim.toml"
    f.write_text("[gps]\nposition_noise_hm = 1.0\n")
    with pytest.raises(ConfigError, match=r"sim.toml: \[gps\] position_noise_hm: unknown setting"):
        load_settings(f)
    f.write_text("[radar]\nrange = 1\n")
    with pytest.raises(ConfigError, match=r"unknown section \[radar\]"):
        load_settings(f)
    f.write_text('[imu]\ngyro_noise_rad_s = "loud"\n')
    with pytest.raises(ConfigError, match=r"\[imu\] gyro_noise_rad_s: expected a finite number"):
        load_settings(f)


def test_vehicle_refuses_rate_not_dividing_physics():
    from froshe_flight.vehicle import Vehicle
    s = load_settings(overrides={"rates_hz": {"gps": 7}})
    with pytest.raises(RateError, match="rates_hz.gps: rate 7 Hz does not divide"):
        Vehicle(SimClock(250), settings=s)
