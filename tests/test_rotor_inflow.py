"""Rotor thrust loss with axial inflow, run in JSBSim: kf omega^2 (1 - |v_axial| / 25 m/s)."""
from __future__ import annotations

import pytest

from froshe_flight.frames import FT_M
from froshe_flight.sim.airframe import load_airframe
from froshe_flight.sim.dynamics import JSBSimDynamics

KF = {"x500": 8.54858e-06, "f550": 1.113966e-05}        # motorConstant, N/(rad/s)^2
LBF_PER_N = 0.22480894


@pytest.mark.parametrize("model", ["x500", "f550"])
@pytest.mark.parametrize("w_m_s, scale", [(0.0, 1.0), (5.0, 0.8), (-5.0, 0.8), (-2.0, 0.92), (30.0, 0.0)])
def test_thrust_at_an_axial_air_speed_follows_the_linear_loss(model, w_m_s, scale):
    af = load_airframe(model)
    d = JSBSimDynamics(af, 0.004, 47.0, 8.0, 400.0)
    fdm = d.fdm
    fdm["ic/h-agl-ft"] = 200.0 / FT_M
    fdm["ic/w-fps"] = w_m_s / FT_M                         # body z: + descending, - climbing
    assert fdm.run_ic()
    d.set_motor_commands([0.7] * len(af.rotors))
    d.step()
    w = fdm["velocities/w-aero-fps"] * FT_M                # the speed the next step's rotors see
    d.step()
    assert w == pytest.approx(w_m_s, abs=0.1)
    expect = max(0.0, 1.0 - abs(w) / 25.0)
    assert fdm["fcs/rotor-inflow/thrust-scale"] == pytest.approx(expect, abs=1e-12)
    assert expect == pytest.approx(scale, abs=0.005)            # w drifts < 0.1 m/s meanwhile
    for i in range(len(af.rotors)):
        omega = fdm[f"fcs/rotor-{i}/omega-rad_sec"]
        assert omega > 50.0                                 # spinning up towards 0.7 omega_max
        thrust_n = fdm[f"fcs/rotor-{i}/thrust-lbs"] / LBF_PER_N
        assert thrust_n == pytest.approx(KF[model] * omega ** 2 * expect, rel=1e-9, abs=1e-12)
