"""The EKF's IMU buffer (the rows waiting for the delayed horizon) is a preallocated array
that compacts and grows as the horizon needs: its size must never change the estimate."""
from __future__ import annotations

import math

import numpy as np

from froshe_flight.px4.estimator import Ekf
from froshe_flight.px4.params import Params
from froshe_flight.msg import BaroSample, GpsFix

DT = 0.008                      # 125 Hz estimator intervals


def _fly(buffer_rows: int | None, gps_delay_ms: float) -> Ekf:
    """4 s of a yawing, accelerating IMU stream with baro, mag and GPS at 10 Hz."""
    params = Params()
    params["EKF2_GPS_DELAY"] = gps_delay_ms
    params["EKF2_REQ_GPS_H"] = 0.5
    ekf = Ekf(params)
    if buffer_rows is not None:
        ekf._imu = np.zeros((buffer_rows, ekf._imu.shape[1]))
    ekf.initialise((0.0, 0.0, -9.80665), (0.21, 0.0, 0.42))
    for k in range(1, 501):
        t_us = 500_000 + 8000 * k
        s = k * DT
        dang = [0.02 * math.sin(s) * DT, 0.01 * DT, 0.3 * DT]
        dvel = [0.5 * math.cos(2 * s) * DT, 0.2 * DT, -9.80665 * DT]
        ekf.propagate(dang, dvel, DT, t_us)
        if k % 12 == 0:
            fix = GpsFix(t_us, 47.0 + 1e-7 * k, 8.0, 500.0, (0.1, 0.0, 0.0), 0.5, 0.8, 0.2, 3,
                         12)
            ekf.fuse(fix, BaroSample(95000.0, 500.0 + 0.001 * k, 20.0), (0.21, 0.01, 0.42))
    return ekf


def test_the_estimate_does_not_depend_on_the_imu_buffer_size():
    ref = _fly(None, 300.0)              # the longest EKF2_GPS_DELAY: 38 rows wait
    assert ref.status.gps_fusing and ref._cursor[1] - ref._cursor[0] == 300_000 // 8000 + 1
    small = _fly(2, 300.0)               # grows 2 -> 64 rows, compacting on the way
    assert small._imu.shape[0] == 64
    assert (ref.q, ref.v, ref.p, ref.bg, ref.ba) == (small.q, small.v, small.p, small.bg, small.ba)
    assert np.array_equal(ref.P, small.P)
    assert ref.q != _fly(None, 100.0).q  # the horizon matters: the check is not vacuous
