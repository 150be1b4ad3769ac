"""A simple LiPo pack that drains with the power the rotors draw (BAT1_* parameters, which
the airframe sets to the pack it carries; with PX4's defaults, capacity and resistance
unknown, the pack neither drains nor sags, and 0 cells reads 0 V), down to PX4 SITL's
SIM_BAT_MIN_PCT (50 % by default, as PX4 SITL: a long simulated flight is not cut short by
its battery unless the parameter is lowered, e.g. to test low-battery behaviour)."""
from __future__ import annotations

from froshe_flight.px4.params import Params


class Battery:
    """Open-circuit voltage falls linearly from BAT1_V_CHARGED to BAT1_V_EMPTY with charge;
    the pack sags by I * R. Rotor power goes as thrust^1.5 (momentum theory), scaled so an
    X500 hovers near 270 W, as measured X500 V2 hovers do on 4S."""

    IDLE_A = 0.6                 # avionics and companion computer
    ROTOR_FULL_W = 150.0         # one rotor at full thrust

    def __init__(self, params: Params):
        self.params = params
        self.consumed_mah = 0.0
        self.current_a = self.IDLE_A
        self.failed = False                  # injected failure: the pack reads as empty

    @property
    def remaining(self) -> float:
        if self.failed:
            return 0.0
        cap = self.params["BAT1_CAPACITY"]
        charge = max(0.0, 1.0 - self.consumed_mah / cap) if cap > 0 else 1.0
        return max(charge, self.params["SIM_BAT_MIN_PCT"] / 100.0)    # PX4 SITL's floor

    @property
    def cell_voltage_v(self) -> float:
        p = self.params
        ocv = p["BAT1_V_EMPTY"] + (p["BAT1_V_CHARGED"] - p["BAT1_V_EMPTY"]) * self.remaining
        return ocv - self.current_a * max(0.0, p["BAT1_R_INTERNAL"])   # PX4: ohm per cell

    @property
    def voltage_v(self) -> float:
        return self.cell_voltage_v * self.params["BAT1_N_CELLS"]

    def update(self, rotor_thrust_fractions, dt_s: float) -> None:
        power_w = 0
        for u in rotor_thrust_fractions:               # (a NaN output draws nothing)
            power_w += self.ROTOR_FULL_W * (u if u > 0.0 else 0.0) ** 1.5
        pack_v = max(self.params["BAT1_N_CELLS"] * self.params["BAT1_V_EMPTY"], 1.0)
        self.current_a = self.IDLE_A + power_w / pack_v
        self.consumed_mah += self.current_a * dt_s / 3.6
