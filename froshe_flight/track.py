"""Flight track recording: truth, estimate and setpoint side by side, for metrics and plots."""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from froshe_flight.vehicle import Vehicle

COLUMNS = ("t_s",
           "true_n_m", "true_e_m", "true_d_m", "true_vn_m_s", "true_ve_m_s", "true_vd_m_s",
           "true_roll_rad", "true_pitch_rad", "true_yaw_rad",
           "est_n_m", "est_e_m", "est_d_m", "est_vn_m_s", "est_ve_m_s", "est_vd_m_s",
           "est_roll_rad", "est_pitch_rad", "est_yaw_rad",
           "sp_n_m", "sp_e_m", "sp_d_m", "height_agl_m", "motor_min", "motor_max", "armed")


class TrackRecorder:
    """Samples one vehicle every `every_ticks` physics ticks.

    Truth is kept geodetic and expressed, when read, in the frame the estimate lives in (the
    EKF origin, set when GPS aiding starts mid-track): the whole track shares one frame, so
    the truth does not jump when the origin is set.
    """

    def __init__(self, vehicle: Vehicle, every_ticks: int):
        self.vehicle = vehicle
        self.every = every_ticks
        self.rows: list[tuple] = []

    def __call__(self) -> None:
        v = self.vehicle
        if v.clock.tick % self.every:
            return
        motors = [0.0 if u != u else u for u in v.fc.motor_commands] or [0.0]   # actuator_motors
        self.rows.append((v.clock.time_s, *v.dyn.geodetic_rad(), *v.truth_velocity_ned(),
                          *v.truth_euler(), *v.ekf.p, *v.ekf.v, *v.ekf.euler,
                          *v.fc.setpoint.position, v.dyn.height_agl_m(), min(motors), max(motors),
                          float(v.fc.armed)))

    def array(self) -> np.ndarray:
        a = np.array(self.rows, dtype=float).reshape(-1, len(COLUMNS))
        a[:, 1:4] = np.column_stack(self.vehicle.local_origin.to_ned(a[:, 1], a[:, 2], a[:, 3]))
        return a

    def column(self, name: str) -> np.ndarray:
        return self.array()[:, COLUMNS.index(name)]

    def write_csv(self, path: Path) -> None:
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(COLUMNS)
            for row in self.array():
                w.writerow([f"{x:.6f}" if math.isfinite(x) else "" for x in row])


def columns(track: np.ndarray, *names: str) -> np.ndarray:
    return track[:, [COLUMNS.index(n) for n in names]]


def angle_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a - b + np.pi) % (2 * np.pi) - np.pi


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else float("nan")
