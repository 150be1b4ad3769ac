"""Step response of the position loop: `froshe fly --pattern step` (10 m north, offboard
position setpoint, no trajectory) with the figures a PX4 control engineer reads off a step:
rise time 10-90 %, time to 90 %, overshoot, settling within 0.2 m, and the largest tilt.

    python benchmarks/step_response.py [--airframe x500] [--seed 0]
"""
from __future__ import annotations

import argparse
import json

import numpy as np

from benchmarks.control_fidelity import STEP_M, step_figures, true_tilt
from froshe_flight.fly import fly_pattern
from froshe_flight.track import columns


def step_response(flight) -> dict:
    """control_fidelity's step figures, measured from the position before the step, and the
    time to 90 %."""
    track = flight.recorder.array()
    t0, t1 = flight.phases["step"]
    w = (track[:, 0] >= t0) & (track[:, 0] <= t1)
    t = track[w, 0] - t0
    n = columns(track, "true_n_m")
    n0 = n[track[:, 0] < t0, 0][-1]
    n = n[w, 0]
    fig = step_figures(t, n, n0 + STEP_M, true_tilt(track)[w], start=n0)
    t90 = float(t[np.argmax((n - n0) / STEP_M >= 0.9)])
    return {"rise_10_90_s": fig["rise_10_90_s"], "time_to_90pct_s": round(t90, 3),
            "overshoot_pct": fig["overshoot_pct"], "settle_0.2m_s": fig["settle_0.2m_s"],
            "max_tilt_deg": fig["max_tilt_deg"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--airframe", default="x500")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    flight, _ = fly_pattern("step", airframe=args.airframe, seed=args.seed)
    print(json.dumps(step_response(flight)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
