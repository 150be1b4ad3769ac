"""JSBSim adapter: the only module that knows feet, slugs and JSBSim property names.

Everything leaves here in SI units, NED/FRD frames and geodetic degrees/metres.
"""
from __future__ import annotations

import os

import jsbsim

import vehicle_models
from froshe_flight.sim.airframe import Airframe
from froshe_flight.errors import ModelError
from froshe_flight.frames import FT_M, LBF_N, quat_from_euler

_QUIET = False


def _silence_jsbsim() -> None:
    """JSBSim prints a banner and notes to stdout unless its debug level is 0 before loading."""
    global _QUIET
    if not _QUIET:
        os.environ.setdefault("JSBSIM_DEBUG", "0")
        jsbsim.FGJSBBase().debug_lvl = 0
        _QUIET = True


class JSBSimDynamics:
    """One airframe in its own FGFDMExec, stepped at the physics rate."""

    def __init__(self, airframe: Airframe, dt_s: float, lat_deg: float, lon_deg: float,
                 ground_alt_m: float, yaw_rad: float = 0.0):
        _silence_jsbsim()
        self.airframe = airframe
        self.mass_kg = airframe.mass_kg
        fdm = jsbsim.FGFDMExec(str(vehicle_models.root_dir()), None)
        fdm.set_debug_level(0)
        try:
            loaded = fdm.load_model(airframe.model)
        except jsbsim.BaseError as exc:  # pragma: no cover - depends on JSBSim's messages
            raise ModelError(f"JSBSim could not load model {airframe.model!r}: {exc}") from exc
        if not loaded:
            raise ModelError(f"JSBSim could not load model {airframe.model!r}")
        fdm.set_dt(dt_s)
        self.fdm = fdm
        self._ground_alt_m = ground_alt_m
        self.reset(lat_deg, lon_deg, yaw_rad)
        pm = fdm.get_property_manager()
        node = pm.get_node
        self._motor = [node(f"fcs/esc-cmd-rad_sec[{i}]") for i in range(len(airframe.rotors))]
        self._f = [node(f"forces/fb{a}-total-lbs") for a in "xyz"]
        self._pqr = [node(f"velocities/{a}-rad_sec") for a in "pqr"]
        self._euler = [node(f"attitude/{a}") for a in ("phi-rad", "theta-rad", "psi-rad")]
        self._v_ned = [node(f"velocities/v-{a}-fps") for a in ("north", "east", "down")]
        self._lat = node("position/lat-geod-rad")
        self._lon = node("position/long-gc-rad")
        self._h_sl = node("position/h-sl-ft")
        self._h_agl = node("position/h-agl-ft")
        self._omega = [node(f"fcs/rotor-{i}/omega-rad_sec") for i in range(len(airframe.rotors))]
        self._set = [m.set_double_value for m in self._motor]
        self._run = fdm.run
        self._lbf_per_kg = LBF_N / self.mass_kg

    def reset(self, lat_deg: float, lon_deg: float, yaw_rad: float = 0.0) -> None:
        """Place the vehicle at rest on the ground at lat/lon, heading `yaw_rad`."""
        fdm = self.fdm
        fdm["ic/lat-geod-deg"] = lat_deg
        fdm["ic/long-gc-deg"] = lon_deg
        fdm["ic/terrain-elevation-ft"] = self._ground_alt_m / FT_M
        # start with the feet just touching; the gear springs settle within a second
        fdm["ic/h-agl-ft"] = 0.20 / FT_M
        for key in ("u-fps", "v-fps", "w-fps", "p-rad_sec", "q-rad_sec", "r-rad_sec",
                    "phi-rad", "theta-rad"):
            fdm[f"ic/{key}"] = 0.0
        fdm["ic/psi-true-rad"] = yaw_rad
        if not fdm.run_ic():
            raise ModelError(f"JSBSim rejected the initial conditions of {self.airframe.model!r}")

    def set_motor_commands(self, commands) -> None:
        """Rotor speed commands in rad/s, one per rotor, as PX4's gz bridge sends them
        (the rotor model clips them to 0..omega-max)."""
        for setter, value in zip(self._set, commands):
            setter(value)

    def step(self) -> None:
        self._run()

    # --- truth, SI -------------------------------------------------------------------------
    def imu_truth(self) -> tuple[float, float, float, float, float, float]:
        """Body rates (rad/s) and specific force (m/s^2), FRD: what an IMU measures."""
        k, (fx, fy, fz), (p, q, r) = self._lbf_per_kg, self._f, self._pqr
        return (p.get_double_value(), q.get_double_value(), r.get_double_value(),
                fx.get_double_value() * k, fy.get_double_value() * k, fz.get_double_value() * k)

    def euler_rad(self) -> tuple[float, float, float]:
        e = self._euler
        return (e[0].get_double_value(), e[1].get_double_value(), e[2].get_double_value())

    def quaternion(self) -> tuple[float, float, float, float]:
        return quat_from_euler(*self.euler_rad())

    def velocity_ned_m_s(self) -> tuple[float, float, float]:
        v = self._v_ned
        return (v[0].get_double_value() * FT_M, v[1].get_double_value() * FT_M,
                v[2].get_double_value() * FT_M)

    def geodetic_rad(self) -> tuple[float, float, float]:
        """(lat_rad, lon_rad, alt_amsl_m)."""
        return (self._lat.get_double_value(), self._lon.get_double_value(),
                self._h_sl.get_double_value() * FT_M)

    def height_agl_m(self) -> float:
        return self._h_agl.get_double_value() * FT_M

    def rotor_speeds_rad_s(self) -> list[float]:
        return [o.get_double_value() for o in self._omega]

    def motor_commands(self) -> list[float]:
        """The rotor speed commands last set, rad/s."""
        return [m.get_double_value() for m in self._motor]

    @property
    def time_s(self) -> float:
        return self.fdm.get_sim_time()

