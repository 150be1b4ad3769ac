"""Error-state EKF (15 states) estimating attitude, velocity, position and IMU biases.

Structure as PX4 EKF2 (ekf.cpp, estimator_interface.cpp, output_predictor.cpp): the filter
runs on a delayed time horizon, max(EKF2_GPS_DELAY, EKF2_BARO_DELAY, EKF2_MAG_DELAY) behind
now. IMU samples wait in a buffer until the horizon reaches them; each measurement is stamped
with its arrival time less its sensor's delay parameter and fused when the horizon passes that
instant, against the state of that instant. The output predictor brings the filter state to
now through the buffered IMU samples; the control loops fly on it (`q`, `v`, `p`). Where EKF2
blends the output state toward the filter with a complementary filter (EKF2_TAU_VEL/POS),
this output predictor re-integrates the buffer from the corrected filter state after each
correction: the same prediction without its lag, a few dozen samples per second here.
Error state: [dtheta (NED), dv, dp, d_gyro_bias, d_accel_bias]; filterpy does the algebra.
Noise figures are PX4's EKF2_* parameters. The per-sample work (strapdown integration, the
horizon's advance through the IMU buffer, the transition matrix) is compiled kernels over
float64 arrays, the buffer a preallocated array of rows: one kernel call per IMU interval.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import predict as kf_predict
from filterpy.kalman import update as kf_update

from froshe_flight.frames import (G_M_S2, GeoOrigin, euler_from_quat, quat_from_euler,
                                  quat_from_rotvec, quat_mul, quat_normalize, quat_to_dcm_into,
                                  wrap_pi)
from froshe_flight.jit import kernel
from froshe_flight.px4.declination import declination_rad
from froshe_flight.px4.params import Params
from froshe_flight.msg import BaroSample, GpsFix

_PX4_PREDICT_S = 0.01   # EKF2_PREDICT_US: PX4's noise figures are per 10 ms prediction step

# A strapdown state is one float64 array: q (4), v (3), p (3) NED, R (9: body->NED rows).
_NAV = 19
# An IMU buffer row: sample time (us), delta angle (3), delta velocity (3, FRD), dt (s).
_ROW = 8
# Advancing the delayed horizon stops: reached its target, a measurement is due, buffer full.
_REACHED, _DUE, _FULL = 0, 1, 2
_NEVER_US = 1 << 62     # the instant of the next measurement when none is queued


@kernel("void(float64[::1], float64[::1], float64[::1], float64[::1], boolean)")
def _strapdown(nav, bias, row, interval, accumulate):
    """One IMU interval of strapdown integration of `nav` (bias: gyro, accel); with
    `accumulate`, its NED delta velocity and dt are summed into interval (dv[3], T)."""
    dt = row[7]
    # body-frame delta rotation, second order in the delta angle (|dtheta| << 1 rad)
    hx = (row[1] - bias[0] * dt) * 0.5
    hy = (row[2] - bias[1] * dt) * 0.5
    hz = (row[3] - bias[2] * dt) * 0.5
    hw = 1.0 - 0.5 * (hx * hx + hy * hy + hz * hz)
    w, x, y, z = nav[0], nav[1], nav[2], nav[3]
    w, x, y, z = (w * hw - x * hx - y * hy - z * hz, w * hx + x * hw + y * hz - z * hy,
                  w * hy - x * hz + y * hw + z * hx, w * hz + x * hy - y * hx + z * hw)
    n = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    nav[0], nav[1], nav[2], nav[3] = w * n, x * n, y * n, z * n
    quat_to_dcm_into(nav[0:4], nav[10:19])
    fx, fy, fz = row[4] - bias[3] * dt, row[5] - bias[4] * dt, row[6] - bias[5] * dt
    # NED delta velocity of the specific force, and its mean acceleration
    a0 = (nav[10] * fx + nav[11] * fy + nav[12] * fz)
    a1 = (nav[13] * fx + nav[14] * fy + nav[15] * fz)
    a2 = (nav[16] * fx + nav[17] * fy + nav[18] * fz)
    if accumulate:
        interval[0] += a0
        interval[1] += a1
        interval[2] += a2
        interval[3] += dt
    a0, a1, a2 = a0 / dt, a1 / dt, a2 / dt
    g2 = a2 + G_M_S2
    nav[7] += (nav[4] + 0.5 * a0 * dt) * dt
    nav[8] += (nav[5] + 0.5 * a1 * dt) * dt
    nav[9] += (nav[6] + 0.5 * g2 * dt) * dt
    nav[4] += a0 * dt
    nav[5] += a1 * dt
    nav[6] += g2 * dt


@kernel("int64(float64[::1], float64[::1], float64[::1], float64[:, ::1], int64[::1], int64, "
        "int64)")
def _advance_horizon(flt, bias, interval, imu, cursor, target_us, due_us):
    """Integrate the filter state `flt` over the buffered IMU rows cursor[0]:cursor[1] up to
    target_us, stopping when the delayed time cursor[2] reaches due_us (a measurement's
    instant). Returns _REACHED or _DUE."""
    while True:
        if due_us <= cursor[2]:
            return _DUE
        i = cursor[0]
        if i == cursor[1] or imu[i, 0] > target_us:
            return _REACHED
        _strapdown(flt, bias, imu[i], interval, True)
        cursor[2] = int(imu[i, 0])
        cursor[0] = i + 1


@kernel("int64(float64[::1], float64[::1], float64[::1], float64[::1], float64[:, ::1], "
        "int64[::1], int64, float64, float64, float64, float64, float64, float64, float64, int64, "
        "int64)")
def _propagate(out, flt, bias, interval, imu, cursor, time_us, da0, da1, da2, dv0, dv1, dv2,
               dt, target_us, due_us):
    """Buffer an IMU interval, integrate the output state `out` over it, and advance the
    filter's horizon (_advance_horizon). _FULL, with nothing done, if the buffer is full."""
    head, tail = cursor[0], cursor[1]
    if tail == imu.shape[0]:
        if head == 0:
            return _FULL
        for i in range(head, tail):          # move the waiting rows to the front
            imu[i - head, :] = imu[i, :]
        tail -= head
        cursor[0], cursor[1] = 0, tail
    row = imu[tail]
    row[0], row[1], row[2], row[3] = time_us, da0, da1, da2
    row[4], row[5], row[6], row[7] = dv0, dv1, dv2, dt
    cursor[1] = tail + 1
    _strapdown(out, bias, row, interval, False)
    return _advance_horizon(flt, bias, interval, imu, cursor, target_us, due_us)


@kernel("void(float64[::1], float64[::1], float64[::1], float64[::1], float64[:, ::1], "
        "int64[::1])")
def _repredict(out, flt, bias, interval, imu, cursor):
    """The output state brought to now again: the filter state integrated over the rows
    still waiting in the buffer."""
    out[:] = flt
    for i in range(cursor[0], cursor[1]):
        _strapdown(out, bias, imu[i], interval, False)


@kernel("float64(float64[:, ::1], float64[::1], float64[::1])")
def _transition(F, flt, interval):
    """Fill the error-state transition F for the interval the filter integrated since the
    last prediction (its NED delta velocity and length T) and restart the interval; returns T."""
    T = interval[3]
    if T <= 0.0:
        return T
    for i in range(3):
        for j in range(3):
            F[i, 9 + j] = F[3 + i, 12 + j] = -flt[10 + 3 * i + j] * T
    f0, f1, f2 = interval[0], interval[1], interval[2]
    F[3, 0], F[3, 1], F[3, 2] = 0.0, f2, -f1
    F[4, 0], F[4, 1], F[4, 2] = -f2, 0.0, f0
    F[5, 0], F[5, 1], F[5, 2] = f1, -f0, 0.0
    F[6, 3] = F[7, 4] = F[8, 5] = T
    interval[:] = 0.0
    return T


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
    # innovation test ratios of the last fusion, innovation^2 / (gate^2 * innovation variance):
    # above 1 the measurement was rejected (EKF2 estimator_status *_test_ratio)
    vel_test_ratio: float = 0.0
    pos_test_ratio: float = 0.0
    hgt_test_ratio: float = 0.0
    mag_test_ratio: float = 0.0


class Ekf:
    def __init__(self, params: Params):
        self.params = params
        self.declination_lookup: float | None = None   # from the position, once GPS aids
        self.initialised = False
        # output predictor: the estimate at the current time, which control flies on; the
        # kernels keep it in _out, published after each change as plain floats (q a tuple,
        # v and p lists updated in place: callers may hold them)
        self._out = np.zeros(_NAV)
        self.q = (1.0, 0.0, 0.0, 0.0)
        self.v = [0.0, 0.0, 0.0]
        self.p = [0.0, 0.0, 0.0]
        self._flt = np.zeros(_NAV)                  # the filter's state on the delayed horizon
        self._bias = np.zeros(6)                    # gyro bias, accel bias (FRD)
        self.bg = [0.0, 0.0, 0.0]
        self.ba = [0.0, 0.0, 0.0]
        self._set_attitude(self.q, self._out)
        self._set_attitude(self.q, self._flt)
        # IMU samples waiting for the horizon: rows cursor[0]:cursor[1] of a buffer that the
        # kernel compacts and propagate grows; cursor[2] is the delayed time
        self._imu = np.zeros((64, _ROW))
        self._cursor = np.zeros(3, dtype=np.int64)
        self._obs: deque[tuple[int, str, object]] = deque()          # (sample time, kind, data)
        self.P = np.diag([0.1 ** 2] * 3 + [0.5 ** 2] * 3 + [0.5 ** 2] * 3
                         + [0.01 ** 2] * 3 + [0.2 ** 2] * 3)
        self._x0 = np.zeros(15)
        self._F = np.eye(15)
        self._Q: dict[float, np.ndarray] = {}      # process noise by prediction interval T
        self._params_version = -1                  # params.version the next two were read at
        self._horizon_us = 0
        self._noise = (0.0, 0.0, 0.0, 0.0)         # EKF2 gyro, accel, gyro bias, accel bias
        self._interval = np.zeros(4)       # the filter's NED dv and T since the last prediction
        self.origin: GeoOrigin | None = None
        self.status = EstimatorStatus()
        # the last innovation of each aid source and state row, as EKF2 signs them (predicted
        # minus measured, NED): (source, error-state index) -> value; what the logger records
        self.innovations: dict[tuple[str, int], float] = {}
        self._baro_ref: float | None = None
        self._gps_ok_since_us: int | None = None
        self._last_gps_us: int | None = None
        self._gps_stamp_us: int | None = None      # sample time of the newest fix taken in
        self._time_us = 0

    @staticmethod
    def _set_attitude(q, nav: np.ndarray) -> None:
        """Set a strapdown state's quaternion and its rotation matrix."""
        nav[0:4] = q
        quat_to_dcm_into(nav[0:4], nav[10:19])

    @property
    def R(self) -> np.ndarray:
        """The output attitude's rotation matrix body->NED (3x3)."""
        return self._out[10:19].reshape(3, 3)

    @property
    def _delayed_us(self) -> int:
        """The instant the filter state describes."""
        return int(self._cursor[2])

    # --- initialisation and prediction ---------------------------------------------------
    def initialise(self, accel, mag) -> None:
        """Level from the accelerometer, heading from the magnetometer (vehicle at rest)."""
        ax, ay, az = accel
        roll = math.atan2(-ay, -az)
        pitch = math.atan2(ax, math.hypot(ay, az))
        self._set_attitude(quat_from_euler(roll, pitch, 0.0), self._flt)
        yaw = self._mag_heading(mag)
        self.q = quat_from_euler(roll, pitch, yaw)
        self._set_attitude(self.q, self._flt)
        self._set_attitude(self.q, self._out)
        self.initialised = True

    @property
    def horizon_us(self) -> int:
        """How far the filter runs behind now: the longest sensor delay (EKF2 sizes its
        buffers the same way)."""
        if self.params.version != self._params_version:
            self._parameter_update()
        return self._horizon_us

    def _parameter_update(self) -> None:
        """Re-read the parameters the per-sample path uses after any parameter write (PX4's
        parameter_update)."""
        pr = self.params
        self._params_version = pr.version
        self._horizon_us = round(1000 * max(pr["EKF2_GPS_DELAY"], pr["EKF2_BARO_DELAY"],
                                            pr["EKF2_MAG_DELAY"]))
        noise = (pr["EKF2_GYR_NOISE"], pr["EKF2_ACC_NOISE"], pr["EKF2_GYR_B_NOISE"],
                 pr["EKF2_ACC_B_NOISE"])
        if noise != self._noise:
            self._noise = noise
            self._Q.clear()

    def propagate(self, dang, dvel, dt: float, time_us: int) -> None:
        """Take an IMU interval (delta angle, delta velocity, FRD) ending at `time_us`: the
        output predictor integrates it now, the filter when the delayed horizon reaches it."""
        self._time_us = time_us
        target, obs = time_us - self.horizon_us, self._obs
        while True:
            stop = _propagate(self._out, self._flt, self._bias, self._interval, self._imu,
                              self._cursor, time_us, dang[0], dang[1], dang[2], dvel[0], dvel[1],
                              dvel[2], dt, target, obs[0][0] if obs else _NEVER_US)
            if stop != _FULL:
                break
            self._imu = np.concatenate((self._imu, np.zeros_like(self._imu)))
        if stop == _DUE:
            self._advance(target)
        self._publish_output()

    def _advance(self, target: int) -> bool:
        """Move the delayed horizon up to `target`, fusing each measurement at its instant;
        after a correction the output predictor is brought forward again (returns whether)."""
        obs, corrected = self._obs, False
        while _advance_horizon(self._flt, self._bias, self._interval, self._imu, self._cursor,
                               target, obs[0][0] if obs else _NEVER_US) == _DUE:
            corrected |= self._fuse_due()
        if corrected:
            _repredict(self._out, self._flt, self._bias, self._interval, self._imu, self._cursor)
        return corrected

    def predict_covariance(self) -> None:
        """Propagate P over the IMU samples the filter integrated since the last call."""
        T = _transition(self._F, self._flt, self._interval)
        if T <= 0.0:
            return
        _, self.P = kf_predict(self._x0, self.P, self._F, self._process_noise(T))

    def _process_noise(self, T: float) -> np.ndarray:
        """Q for a prediction over T seconds, built once per T and EKF2 noise figures."""
        if self.params.version != self._params_version:
            self._parameter_update()
        Q = self._Q.get(T)
        if Q is None:
            if len(self._Q) > 16:            # T is a float sum: a handful of values recur
                self._Q.clear()
            k = T * _PX4_PREDICT_S
            gyr, acc, gyr_b, acc_b = self._noise
            Q = self._Q[T] = np.diag([gyr ** 2 * k] * 3 + [acc ** 2 * k] * 3 + [1e-9] * 3
                                     + [gyr_b ** 2 * k] * 3 + [acc_b ** 2 * k] * 3)
        return Q

    # --- fusion -------------------------------------------------------------------------
    def fuse(self, gps: GpsFix | None = None, baro: BaroSample | None = None,
             mag: tuple[float, float, float] | None = None) -> None:
        """Queue the measurements that arrived on this tick, each at its arrival time less
        its sensor's delay (EKF2_*_DELAY), for fusion when the delayed horizon reaches it."""
        pr, now = self.params, self._time_us
        obs = self._obs
        if gps is not None:
            # EKF2 (setGpsData) takes a fix only if it is newer than the last one: a receiver
            # repeating an old fix (PX4 SITL's stuck GPS) feeds the filter nothing
            if self._gps_stamp_us is not None and gps.time_us <= self._gps_stamp_us:
                gps = None
            else:
                self._gps_stamp_us = gps.time_us
        for kind, data, delay in (("gps", gps, "EKF2_GPS_DELAY"), ("baro", baro, "EKF2_BARO_DELAY"),
                                  ("mag", mag, "EKF2_MAG_DELAY")):
            if data is not None:
                t = now - round(1000 * pr[delay])
                k = len(obs)
                while k and obs[k - 1][0] > t:     # keep the queue in time order
                    k -= 1
                obs.insert(k, (t, kind, data))
        if self._advance(now - self.horizon_us):
            self._publish_output()

    def _fuse_due(self) -> bool:
        """Fuse the queued measurements whose instant the horizon has reached, in one stacked
        correction. Each row is gated on its own innovation (EKF2_*_GATE); rejected rows are
        counted and left out. Before GPS aiding first starts, a fake-position constraint
        stops horizontal drift (EKF2 on the ground); a later GPS outage is flown by dead
        reckoning. Returns whether the state was changed."""
        due = {}
        obs = self._obs
        while obs and obs[0][0] <= self._delayed_us:
            _, kind, data = obs.popleft()
            due[kind] = data                       # the newest of a kind, if several
        gps, baro, mag = due.get("gps"), due.get("baro"), due.get("mag")
        pr = self.params
        rows: list[tuple[float, int, float, float, str]] = []   # residual, state, sign, var, src
        # the GPS checks may reset the state to the fix: read it after them
        usable, reset = self._gps_usable(gps) if gps is not None else (False, False)
        v, p = self._flt[4:7].tolist(), self._flt[7:10].tolist()
        if usable:
            pos = self.origin.to_ned(math.radians(gps.lat_deg), math.radians(gps.lon_deg),
                                     gps.alt_m)
            r_h = max(pr["EKF2_GPS_P_NOISE"], gps.eph_m) ** 2
            r_v = max(1.5 * pr["EKF2_GPS_P_NOISE"], gps.epv_m) ** 2
            r_vel = max(pr["EKF2_GPS_V_NOISE"], gps.sacc_m_s) ** 2
            for i in range(3):
                rows.append((pos[i] - p[i], 6 + i, 1.0, r_v if i == 2 else r_h,
                             "gps_p" if i < 2 else "gps_h"))
            for i in range(3):
                rows.append((gps.vel_ned_m_s[i] - v[i], 3 + i, 1.0, r_vel, "gps_v"))
        if baro is not None:
            if self._baro_ref is None:
                self._baro_ref = baro.altitude_m + p[2]
            h = baro.altitude_m - self._baro_ref
            rows.append((h + p[2], 8, -1.0, pr["EKF2_BARO_NOISE"] ** 2, "baro"))
        if mag is not None:
            innov = wrap_pi(self._mag_heading(mag) - euler_from_quat(self._flt[0:4].tolist())[2])
            rows.append((innov, 2, 1.0, pr["EKF2_HEAD_NOISE"] ** 2, "mag"))
        if self.origin is None and (baro is not None or mag is not None):
            rows.append((-p[0], 6, 1.0, 0.5 ** 2, "fake"))
            rows.append((-p[1], 7, 1.0, 0.5 ** 2, "fake"))
        if rows:
            self.predict_covariance()              # P up to this instant first
            self._fuse_rows(rows)
        self._update_health()
        return bool(rows) or reset

    _GATES = {"gps_p": "EKF2_GPS_P_GATE", "gps_h": "EKF2_GPS_P_GATE", "gps_v": "EKF2_GPS_V_GATE",
              "baro": "EKF2_BARO_GATE"}
    _RATIO = {"gps_p": "pos_test_ratio", "gps_v": "vel_test_ratio", "baro": "hgt_test_ratio",
              "mag": "mag_test_ratio"}         # EKF2 reports the height ratio of the height source

    def _fuse_rows(self, rows) -> None:
        P, pr, st = self.P, self.params, self.status
        variance = P.diagonal().tolist()
        keep = []
        ratios: dict[str, float] = {}              # the largest test ratio of each aid source
        innovations = self.innovations
        for residual, idx, sign, var, src in rows:
            innovations[src, idx] = -sign * residual
            gate = pr[self._GATES[src]] if src in self._GATES else 5.0
            ratio = residual * residual / (gate * gate * (variance[idx] + var))
            ratios[src] = max(ratios.get(src, 0.0), ratio)
        failed = {src for src, ratio in ratios.items() if ratio > 1.0}
        for residual, idx, sign, var, src in rows:
            # EKF2 gates each aid source as a whole: GNSS velocity (3 axes) and horizontal
            # position (2 axes) are rejected together when any axis fails
            if src in failed and src != "fake":
                if src.startswith("gps"):
                    st.rejected_gps += 1
                elif src == "baro":
                    st.rejected_baro += 1
                continue
            keep.append((residual, idx, sign, var))
        for src, ratio in ratios.items():
            if src in self._RATIO:
                setattr(st, self._RATIO[src], ratio)
        if not keep:
            return
        H = np.zeros((len(keep), 15))
        for k, (_, idx, sign, _) in enumerate(keep):
            H[k, idx] = sign
        z = np.array([r[0] for r in keep])
        R = np.diag([r[3] for r in keep])
        dx, self.P = kf_update(self._x0, P, z, R, H)
        self._inject(dx)

    @property
    def aiding_lost_us(self) -> int:
        """How long the filter has dead-reckoned since its last usable GPS fix (0 if aided)."""
        if self.status.gps_fusing or self._last_gps_us is None:
            return 0
        return self._delayed_us - self._last_gps_us

    @property
    def declination(self) -> float:
        """Looked up from the position once GPS aids (EKF2_DECL_TYPE bit 0), else the
        EKF2_MAG_DECL parameter."""
        if self.declination_lookup is not None and int(self.params["EKF2_DECL_TYPE"]) & 1:
            return self.declination_lookup
        return math.radians(self.params["EKF2_MAG_DECL"])

    def _look_up_declination(self, fix: GpsFix) -> None:
        """Declination from the fix's position (EKF2 updateWmm). The heading came from the
        magnetometer with the declination used so far: on the first lookup, or a change of
        more than 1 degree, it is reset by the change, as EKF2 requests a mag yaw reset."""
        before = self.declination
        first = self.declination_lookup is None
        self.declination_lookup = declination_rad(fix.lat_deg, fix.lon_deg)
        change = self.declination - before
        if change and (first or abs(change) > math.radians(1.0)):
            q = quat_mul(quat_from_rotvec(0.0, 0.0, change), self._flt[0:4].tolist())
            self._set_attitude(quat_normalize(q), self._flt)
        if first and int(self.params["EKF2_DECL_TYPE"]) & 3 == 3:   # bit 1: keep for next boot
            self.params.set("EKF2_MAG_DECL", round(math.degrees(self.declination_lookup), 1),
                            "EKF2 declination lookup")

    def _gps_usable(self, fix: GpsFix) -> tuple[bool, bool]:
        """GNSS quality checks and the start/restart of GPS aiding, as EKF2 does: (usable,
        whether the state was reset to the fix). `fix.time_us` is the arrival time; the
        instant it describes is the delayed horizon now."""
        pr, st = self.params, self.status
        st.gps_checks_ok = (fix.fix_type >= 3 and fix.eph_m <= pr["EKF2_REQ_EPH"]
                            and fix.epv_m <= pr["EKF2_REQ_EPV"]
                            and fix.satellites >= pr["EKF2_REQ_NSATS"]
                            and fix.sacc_m_s <= pr["EKF2_REQ_SACC"])
        if not st.gps_checks_ok:
            self._gps_ok_since_us = None
            return False, False
        t = self._delayed_us
        if self._gps_ok_since_us is None:
            self._gps_ok_since_us = t
        self._last_gps_us = t
        if self.origin is None and (t - self._gps_ok_since_us) * 1e-6 < pr["EKF2_REQ_GPS_H"]:
            return False, False
        self._look_up_declination(fix)
        if st.gps_fusing:
            return True, False
        if self.origin is None:
            # start aiding: the EKF origin is this fix, the current height estimate is kept
            self.origin = GeoOrigin(fix.lat_deg, fix.lon_deg, fix.alt_m + self._flt[9].item())
        # (re)start aiding: reset horizontal position and velocity to the fix, as EKF2 does
        pos = self.origin.to_ned(math.radians(fix.lat_deg), math.radians(fix.lon_deg), fix.alt_m)
        self._flt[7], self._flt[8] = pos[0], pos[1]
        self._flt[4:7] = fix.vel_ned_m_s
        for i, var in ((6, fix.eph_m ** 2), (7, fix.eph_m ** 2), (3, fix.sacc_m_s ** 2),
                       (4, fix.sacc_m_s ** 2), (5, fix.sacc_m_s ** 2)):
            self.P[i, :] = 0.0
            self.P[:, i] = 0.0
            self.P[i, i] = var
        st.gps_fusing = True
        return True, True

    def _inject(self, dx: np.ndarray) -> None:
        """Move the nominal state by the estimated error; the error state returns to zero."""
        r = dx.tolist()
        self._set_attitude(quat_normalize(quat_mul(quat_from_rotvec(r[0], r[1], r[2]),
                                                   self._flt[0:4].tolist())), self._flt)
        self._flt[4:10] += dx[3:9]
        self._bias += dx[9:15]
        b = self._bias.tolist()
        self.bg[:], self.ba[:] = b[0:3], b[3:6]   # in place: callers may hold these lists

    def _mag_heading(self, mag) -> float:
        roll, pitch, _ = euler_from_quat(self._flt[0:4].tolist())
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        mx = mag[0] * cp + mag[1] * sr * sp + mag[2] * cr * sp
        my = mag[1] * cr - mag[2] * sr
        return wrap_pi(math.atan2(-my, mx) + self.declination)

    def _update_health(self) -> None:
        st, P = self.status, self.P.diagonal().tolist()   # the variances, as plain floats
        if st.gps_fusing and self._last_gps_us is not None and \
                self._delayed_us - self._last_gps_us > 1_000_000:
            st.gps_fusing = False          # dead reckoning; aiding resumes on the next good fix
            self._gps_ok_since_us = None
            st.gps_checks_ok = False
        tilt_var = P[0] + P[1]
        st.attitude_ok = self.initialised and tilt_var < math.radians(3.0) ** 2
        st.pos_horiz_std_m = math.sqrt(P[6] + P[7])
        st.pos_vert_std_m = math.sqrt(P[8])
        st.vel_std_m_s = math.sqrt(P[3] + P[4] + P[5])
        st.converged = (st.attitude_ok and st.gps_fusing and st.pos_horiz_std_m < 1.0
                        and st.vel_std_m_s < 1.0)

    def _publish_output(self) -> None:
        s = self._out.tolist()
        self.q = (s[0], s[1], s[2], s[3])
        self.v[:] = s[4:7]
        self.p[:] = s[7:10]

    @property
    def euler(self) -> tuple[float, float, float]:
        return euler_from_quat(self.q)
