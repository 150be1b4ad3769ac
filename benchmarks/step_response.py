"""Step response of the position loop: `froshe fly --pattern step` (10 m north, offboard
position setpoint, no trajectory) with the figures a PX4 control engineer reads off a step:
rise time 10-90 %, time to 90 %, overshoot, settling within 0.2 m, and the largest tilt.

    python benchmarks/step_response.py [--airframe x500] [--seed 0]
"""
from __future__ import annotations

import argparse
import json
import math

import numpy as np

from froshe_flight.fly import fly_pattern
from froshe_flight.track import columns


def step_figures(flight) -> dict:
    track = flight.recorder.array()
    t0, t1 = flight.phases["step"]
    w = (track[:, 0] >= t0) & (track[:, 0] <= t1)
    t = track[w, 0] - t0
    n, roll, pitch = columns(track[w], "true_n_m", "true_roll_rad", "true_pitch_rad").T
    n0 = columns(track[track[:, 0] < t0], "true_n_m")[-1, 0]
    x = (n - n0) / 10.0                                           # progress, 1 = at target
    t10, t90 = t[np.argmax(x >= 0.1)], t[np.argmax(x >= 0.9)]
    off = np.nonzero(np.abs(n - n0 - 10.0) > 0.2)[0]
    tilt = np.degrees(np.arccos(np.clip(np.cos(roll) * np.cos(pitch), -1.0, 1.0)))
    return {"rise_10_90_s": round(float(t90 - t10), 3), "time_to_90pct_s": round(float(t90), 3),
            "overshoot_pct": round(max(0.0, float(x.max() - 1.0)) * 100.0, 2),
            "settle_0.2m_s": round(float(t[off[-1] + 1]) if len(off) and off[-1] + 1 < len(t)
                                   else math.inf, 3),
            "max_tilt_deg": round(float(tilt.max()), 2)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--airframe", default="x500")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    flight, _ = fly_pattern("step", airframe=args.airframe, seed=args.seed)
    print(json.dumps(step_figures(flight)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
