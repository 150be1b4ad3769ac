"""Error-state EKF (15 states) estimating attitude, velocity, position and IMU biases.

Structure as PX4 EKF2 (docs: tuning_the_ecl_ekf): the nominal state is integrated on every
IMU sample (PX4's output predictor), the covariance is propagated at a lower fixed rate and
GPS position/velocity, barometric height and magnetic heading are fused as they arrive.
Error state: [dtheta (NED), dv, dp, d_gyro_bias, d_accel_bias]; filterpy does the algebra.
Noise figures are PX4's EKF2_* parameters.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import predict as kf_predict
from filterpy.kalman import update as kf_update

from froshe_flight.frames import (G_M_S2, GeoOrigin, euler_from_quat, quat_from_euler,
                                  quat_from_rotvec, quat_mul, quat_normalize, quat_to_dcm,
                                  rotate, wrap_pi)
from froshe_flight.params import Params
from froshe_flight.sensors import BaroSample, GpsFix

_PX4_PREDICT_S = 0.01   # EKF2_PREDICT_US: PX4's noise figures are per 10 ms prediction step
_I3 = np.eye(3)


def _skew(v) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@dataclass
class EstimatorStatus:
    """Health flags the autopilot reports (SYS_STATUS, ESTIMATOR_STATUS)."""
    attitude_ok: bool = False
    gps_checks_ok: bool = False
    gps_fusing: bool = False
    converged: bool = False
    pos_horiz_std_m: float = float("inf")
    pos_vert_std_m: float = float("inf")
    vel_std_m_s: float = float("inf")
    rejected_gps: int = 0
    rejected_baro: int = 0


class Ekf:
    def __init__(self, params: Params, mag_field_ned: tuple[float, float, float]):
        self.params = params
        self.declination = math.atan2(mag_field_ned[1], mag_field_ned[0])
        self.initialised = False
        self.q = (1.0, 0.0, 0.0, 0.0)
        self.v = [0.0, 0.0, 0.0]
        self.p = [0.0, 0.0, 0.0]
        self.bg = [0.0, 0.0, 0.0]
        self.ba = [0.0, 0.0, 0.0]
        self.R = quat_to_dcm(self.q)
        self.P = np.diag([0.1 ** 2] * 3 + [0.5 ** 2] * 3 + [0.5 ** 2] * 3
                         + [0.01 ** 2] * 3 + [0.2 ** 2] * 3)
        self._x0 = np.zeros(15)
        self._dv_ned = [0.0, 0.0, 0.0]
        self._dt_sum = 0.0
        self.origin: GeoOrigin | None = None
        self.status = EstimatorStatus()
        self._baro_ref: float | None = None
        self._gps_ok_since_us: int | None = None
        self._last_gps_us: int | None = None
        self._time_us = 0

    # --- initialisation and prediction ---------------------------------------------------
    def initialise(self, accel, mag) -> None:
        """Level from the accelerometer, heading from the magnetometer (vehicle at rest)."""
        ax, ay, az = accel
        roll = math.atan2(-ay, -az)
        pitch = math.atan2(ax, math.hypot(ay, az))
        self.q = quat_from_euler(roll, pitch, 0.0)
        yaw = self._mag_heading(mag)
        self.q = quat_from_euler(roll, pitch, yaw)
        self.R = quat_to_dcm(self.q)
        self.initialised = True

    def propagate(self, gyro, accel, dt: float, time_us: int) -> None:
        """Integrate the nominal state over one IMU sample (delta angle / delta velocity)."""
        self._time_us = time_us
        bg, ba = self.bg, self.ba
        self.q = quat_normalize(quat_mul(self.q, quat_from_rotvec(
            (gyro[0] - bg[0]) * dt, (gyro[1] - bg[1]) * dt, (gyro[2] - bg[2]) * dt)))
        R = self.R = quat_to_dcm(self.q)
        a = rotate(R, (accel[0] - ba[0], accel[1] - ba[1], accel[2] - ba[2]))
        v, p, dv = self.v, self.p, self._dv_ned
        for i in range(3):
            ai = a[i] + (G_M_S2 if i == 2 else 0.0)
            p[i] += (v[i] + 0.5 * ai * dt) * dt
            v[i] += ai * dt
            dv[i] += a[i] * dt
        self._dt_sum += dt

    def predict_covariance(self) -> None:
        """Propagate P over the IMU samples integrated since the last call."""
        T = self._dt_sum
        if T <= 0.0:
            return
        R = np.array(self.R)
        f_ned = np.array(self._dv_ned) / T
        F = np.eye(15)
        F[0:3, 9:12] = -R * T
        F[3:6, 0:3] = -_skew(f_ned) * T
        F[3:6, 12:15] = -R * T
        F[6:9, 3:6] = _I3 * T
        pr = self.params
        k = T * _PX4_PREDICT_S
        q = np.empty(15)
        q[0:3] = pr["EKF2_GYR_NOISE"] ** 2 * k
        q[3:6] = pr["EKF2_ACC_NOISE"] ** 2 * k
        q[6:9] = 1e-9
        q[9:12] = pr["EKF2_GYR_B_NOISE"] ** 2 * k
        q[12:15] = pr["EKF2_ACC_B_NOISE"] ** 2 * k
        _, self.P = kf_predict(self._x0, self.P, F, np.diag(q))
        self._dv_ned = [0.0, 0.0, 0.0]
        self._dt_sum = 0.0

    # --- fusion -------------------------------------------------------------------------
    def _fuse(self, residual: np.ndarray, H: np.ndarray, R: np.ndarray, gate_sd: float) -> bool:
        """One correction; rejected (False) if any innovation exceeds its gate."""
        S = H @ self.P @ H.T + R
        if np.any(residual ** 2 > gate_sd ** 2 * np.diag(S)):
            return False
        dx, P = kf_update(self._x0, self.P, residual, R, H)
        self.P = 0.5 * (P + P.T)
        self._inject(dx)
        return True

    def _inject(self, dx: np.ndarray) -> None:
        self.q = quat_normalize(quat_mul(quat_from_rotvec(dx[0], dx[1], dx[2]), self.q))
        self.R = quat_to_dcm(self.q)
        for i in range(3):
            self.v[i] += dx[3 + i]
            self.p[i] += dx[6 + i]
            self.bg[i] += dx[9 + i]
            self.ba[i] += dx[12 + i]

    def fuse_gps(self, fix: GpsFix) -> None:
        pr, st = self.params, self.status
        st.gps_checks_ok = (fix.fix_type >= 3 and fix.eph_m <= pr["EKF2_REQ_EPH"]
                            and fix.epv_m <= pr["EKF2_REQ_EPV"]
                            and fix.satellites >= pr["EKF2_REQ_NSATS"]
                            and fix.sacc_m_s <= pr["EKF2_REQ_SACC"])
        if not st.gps_checks_ok:
            self._gps_ok_since_us = None
            return
        if self._gps_ok_since_us is None:
            self._gps_ok_since_us = fix.time_us
        self._last_gps_us = fix.time_us
        if not st.gps_fusing:
            if self.origin is None:
                if (fix.time_us - self._gps_ok_since_us) * 1e-6 < pr["EKF2_REQ_GPS_H"]:
                    return
                # start aiding: the EKF origin is this fix, the current height estimate is kept
                self.origin = GeoOrigin(fix.lat_deg, fix.lon_deg, fix.alt_m + self.p[2])
            # (re)start aiding: reset horizontal position and velocity to the fix, as EKF2 does
            pos = self.origin.to_ned(math.radians(fix.lat_deg), math.radians(fix.lon_deg),
                                     fix.alt_m)
            self.p[0], self.p[1] = pos[0], pos[1]
            self.v[:] = list(fix.vel_ned_m_s)
            for i, var in ((6, fix.eph_m ** 2), (7, fix.eph_m ** 2), (3, fix.sacc_m_s ** 2),
                           (4, fix.sacc_m_s ** 2), (5, fix.sacc_m_s ** 2)):
                self.P[i, :] = 0.0
                self.P[:, i] = 0.0
                self.P[i, i] = var
            st.gps_fusing = True
        pos = self.origin.to_ned(math.radians(fix.lat_deg), math.radians(fix.lon_deg), fix.alt_m)
        r_h = max(pr["EKF2_GPS_P_NOISE"], fix.eph_m) ** 2
        r_v = max(1.5 * pr["EKF2_GPS_P_NOISE"], fix.epv_m) ** 2
        r_vel = max(pr["EKF2_GPS_V_NOISE"], fix.sacc_m_s) ** 2
        z = np.array([pos[0] - self.p[0], pos[1] - self.p[1], pos[2] - self.p[2],
                      fix.vel_ned_m_s[0] - self.v[0], fix.vel_ned_m_s[1] - self.v[1],
                      fix.vel_ned_m_s[2] - self.v[2]])
        H = np.zeros((6, 15))
        H[0:3, 6:9] = _I3
        H[3:6, 3:6] = _I3
        R = np.diag([r_h, r_h, r_v, r_vel, r_vel, r_vel])
        if not self._fuse(z, H, R, max(pr["EKF2_GPS_P_GATE"], pr["EKF2_GPS_V_GATE"])):
            st.rejected_gps += 1
        self._update_health()

    def fuse_baro(self, baro: BaroSample) -> None:
        if self._baro_ref is None:
            self._baro_ref = baro.altitude_m + self.p[2]
        h = baro.altitude_m - self._baro_ref
        H = np.zeros((1, 15))
        H[0, 8] = -1.0
        R = np.array([[self.params["EKF2_BARO_NOISE"] ** 2]])
        if not self._fuse(np.array([h + self.p[2]]), H, R, self.params["EKF2_BARO_GATE"]):
            self.status.rejected_baro += 1
        if not self.status.gps_fusing:
            self._fuse_fake_position()
        self._update_health()

    def _fuse_fake_position(self) -> None:
        """Without GPS, constrain horizontal drift as EKF2's fake-position fusion does."""
        H = np.zeros((2, 15))
        H[0, 6] = H[1, 7] = 1.0
        self._fuse(np.array([-self.p[0], -self.p[1]]), H, np.diag([0.5 ** 2] * 2), 1e6)

    def _mag_heading(self, mag) -> float:
        roll, pitch, _ = euler_from_quat(self.q)
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        mx = mag[0] * cp + mag[1] * sr * sp + mag[2] * cr * sp
        my = mag[1] * cr - mag[2] * sr
        return wrap_pi(math.atan2(-my, mx) + self.declination)

    def fuse_mag(self, mag) -> None:
        innov = wrap_pi(self._mag_heading(mag) - euler_from_quat(self.q)[2])
        H = np.zeros((1, 15))
        H[0, 2] = 1.0
        self._fuse(np.array([innov]), H, np.array([[self.params["EKF2_HEAD_NOISE"] ** 2]]), 5.0)

    def _update_health(self) -> None:
        st, P = self.status, self.P
        if st.gps_fusing and self._last_gps_us is not None and \
                self._time_us - self._last_gps_us > 1_000_000:
            st.gps_fusing = False          # dead reckoning; aiding resumes on the next good fix
            self._gps_ok_since_us = None
            st.gps_checks_ok = False
        tilt_var = P[0, 0] + P[1, 1]
        st.attitude_ok = self.initialised and tilt_var < math.radians(3.0) ** 2
        st.pos_horiz_std_m = math.sqrt(P[6, 6] + P[7, 7])
        st.pos_vert_std_m = math.sqrt(P[8, 8])
        st.vel_std_m_s = math.sqrt(P[3, 3] + P[4, 4] + P[5, 5])
        st.converged = (st.attitude_ok and st.gps_fusing and st.pos_horiz_std_m < 1.0
                        and st.vel_std_m_s < 1.0)

    @property
    def euler(self) -> tuple[float, float, float]:
        return euler_from_quat(self.q)
