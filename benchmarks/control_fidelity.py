"""Control fidelity: our step, auto goto, square and hover figures next to PX4's algorithm's.

    PYTHONPATH=$PWD python -m benchmarks.control_fidelity [--seed 0]

Only figures read from the flown tracks are compared (truth, estimate, setpoint columns),
never the control laws' internals. The PX4 columns:
- offboard step (`froshe fly --pattern step`, a 10 m position step): PX4's PositionControl
  cascade as its source states it (position P -> velocity PID -> acceleration, tilt limited to
  MPC_TILTMAX_AIR, velocity set-point clamped to MPC_XY_VEL_MAX, no smoothing of offboard
  set-points) flown on a point mass whose tilt follows its set-point with the attitude loop's
  time constant 1 / MC_PITCH_P, with PX4's default gains from params.toml;
- auto goto (Hold reposition 10 m north, through the commander and navigator): the closed-form
  minimum time of a jerk-limited rest-to-rest move (MPC_JERK_AUTO, MPC_ACC_HOR,
  MPC_XY_CRUISE), and PX4's PositionSmoothing trajectory itself (followed exactly);
- square (offboard 2 m/s polyline): the same point-mass cascade tracking the same reference;
- hover: no control-law reference (its error is the estimator's and sensor noise's).
"""
from __future__ import annotations

import argparse
import json
import math

import numpy as np

from froshe_flight.frames import G_M_S2
from froshe_flight.fly import fly_pattern, new_flight
from froshe_flight.px4.autopilot import Autopilot
from froshe_flight.px4.modes import Px4Mode
from froshe_flight.px4.motion_planning import Limits, PositionSmoothing, rest_to_rest_time
from froshe_flight.px4.params import Params
from froshe_flight.track import columns

STEP_M = 10.0


def step_figures(t, x, target, tilt_rad=None, error=None, start=None) -> dict:
    """Rise 10-90 %, overshoot, time to stay within 0.2 m, max tilt, tracking RMS; progress
    measured from `start` (default: the first sample)."""
    x0 = x[0] if start is None else start
    frac = (x - x0) / (target - x0)
    rise = float(t[np.argmax(frac >= 0.9)] - t[np.argmax(frac >= 0.1)])
    outside = np.nonzero(np.abs(x - target) > 0.2)[0]
    settle = float(t[outside[-1] + 1] - t[0]) if len(outside) and outside[-1] + 1 < len(t) else math.inf
    out = {"rise_10_90_s": round(rise, 3),
           "overshoot_pct": round(max(0.0, float(frac.max() - 1.0)) * 100.0, 2),
           "settle_0.2m_s": round(settle, 3)}
    if tilt_rad is not None:
        out["max_tilt_deg"] = round(math.degrees(float(np.max(tilt_rad))), 2)
    if error is not None:
        out["tracking_rms_m"] = round(float(np.sqrt(np.mean(error ** 2))), 4)
    return out


def true_tilt(track) -> np.ndarray:
    """True tilt of the body z axis from vertical, per track row."""
    roll, pitch = columns(track, "true_roll_rad", "true_pitch_rad").T
    return np.arccos(np.clip(np.cos(roll) * np.cos(pitch), -1.0, 1.0))


def px4_cascade(reference, dt: float, seconds: float, params: Params):
    """PX4's position/velocity cascade on a point mass (north-east); `reference(t)` gives the
    set-point (position, velocity feed-forward). Returns t, position, tilt, set-point."""
    p = params
    kp, vp, vi, vd = p["MPC_XY_P"], p["MPC_XY_VEL_P_ACC"], p["MPC_XY_VEL_I_ACC"], p["MPC_XY_VEL_D_ACC"]
    a_max = G_M_S2 * math.tan(math.radians(p["MPC_TILTMAX_AIR"]))
    tau = 1.0 / p["MC_PITCH_P"]
    pos, vel, acc = np.zeros(2), np.zeros(2), np.zeros(2)
    integ, dvel = np.zeros(2), np.zeros(2)
    alpha = dt / (dt + 1.0 / (2 * math.pi * 5.0))            # MPC_VELD_LP 5 Hz
    rows = []
    for k in range(int(seconds / dt)):
        t = k * dt
        sp_p, sp_v = reference(t)
        v_sp = sp_v + kp * (sp_p - pos)
        n = np.linalg.norm(v_sp)
        if n > p["MPC_XY_VEL_MAX"]:
            v_sp *= p["MPC_XY_VEL_MAX"] / n
        err = v_sp - vel
        a_sp = vp * err + integ - vd * dvel
        n = np.linalg.norm(a_sp)
        if n > a_max:
            a_sp *= a_max / n
        else:
            integ += vi * err * dt                            # anti-windup: hold when saturated
        acc += (a_sp - acc) * (dt / tau)                       # attitude loop: first-order lag
        vel_prev = vel.copy()
        vel = vel + acc * dt
        pos = pos + vel * dt
        dvel += alpha * ((vel - vel_prev) / dt - dvel)
        rows.append((t, *pos, math.atan(np.linalg.norm(acc) / G_M_S2), *sp_p))
    r = np.array(rows)
    return r[:, 0], r[:, 1:3], r[:, 3], r[:, 4:6]


def offboard_step(seed: int) -> dict:
    f, _ = fly_pattern("step", seed=seed)
    track = f.recorder.array()
    t0, t1 = f.phases["step"]
    w = (track[:, 0] >= t0) & (track[:, 0] <= t1)
    n = columns(track, "true_n_m")[w, 0]
    ours = step_figures(track[w, 0], n, n[0] + STEP_M, true_tilt(track)[w])
    ours["duration_s"] = round(t1 - t0, 2)
    params = f.vehicle.params
    t, pos, tilt, _ = px4_cascade(lambda t: (np.array([STEP_M, 0.0]), np.zeros(2)),
                                  0.004, t1 - t0, params)
    px4 = step_figures(t, pos[:, 0], STEP_M, tilt)
    return {"ours": ours, "px4_cascade_point_mass": px4}


def auto_goto(seed: int) -> dict:
    """Take off, hold, then a Hold reposition 10 m north, all through the commander."""
    f = new_flight(seed=seed)
    v = f.vehicle
    ap = Autopilot(v.fc)
    com = ap.commander

    def tick():
        ap.update()
        f.sim.step()
        f.recorder()

    def run_until(cond, timeout_s):
        for _ in range(f.sim.clock.ticks(timeout_s)):
            if cond():
                return True
            tick()
        raise RuntimeError("auto goto: timed out")

    run_until(lambda: com.home is not None and v.ekf.status.converged, 60.0)
    com.arm()
    com.takeoff(math.nan)
    run_until(lambda: com.mode == Px4Mode.AUTO_LOITER and not com.landed, 60.0)
    for _ in range(f.sim.clock.ticks(4.0)):
        tick()
    n0, e0, d0 = v.fc.setpoint.position
    lat, lon, alt = v.ekf.origin.to_geodetic(n0 + STEP_M, e0, d0)
    start = f.sim.clock.time_s
    com.reposition(lat, lon, alt, math.nan, -1.0)
    for _ in range(f.sim.clock.ticks(12.0)):
        tick()
    track = f.recorder.array()
    w = track[:, 0] >= start
    n = columns(track, "true_n_m")[w, 0]
    sp = columns(track, "sp_n_m", "sp_e_m")[w]
    true_ne = columns(track, "true_n_m", "true_e_m")[w]
    ours = step_figures(track[w, 0], n, n0 + STEP_M, true_tilt(track)[w],
                        np.linalg.norm(true_ne - sp, axis=1))
    p = v.params
    lim = Limits(p["MPC_JERK_AUTO"], p["MPC_ACC_HOR"], p["MPC_XY_VEL_MAX"], p["MPC_XY_CRUISE"],
                 p["NAV_ACC_RAD"], p["NAV_MC_ALT_RAD"], p["MPC_XY_TRAJ_P"], p["MPC_XY_ERR_MAX"],
                 p["MPC_Z_ERR_MAX"])
    ps = PositionSmoothing(lim)
    ps.set_vertical(p["MPC_ACC_DOWN_MAX"], p["MPC_Z_V_AUTO_DN"])
    ps.reset((0, 0, 0), (0, 0, 0), (0, 0, 0))
    dt = com.dt
    rows = []
    for k in range(int(12.0 / dt)):
        out = ps.update(ps.position, [(0, 0, 0), (STEP_M, 0, 0), (STEP_M, 0, 0)], dt=dt)
        rows.append(((k + 1) * dt, out.position[0]))
    r = np.array(rows)
    px4 = step_figures(np.concatenate(([0.0], r[:, 0])), np.concatenate(([0.0], r[:, 1])), STEP_M)
    px4["closed_form_min_time_s"] = round(rest_to_rest_time(
        STEP_M, p["MPC_JERK_AUTO"], p["MPC_ACC_HOR"], p["MPC_XY_CRUISE"]), 3)
    return {"ours": ours, "px4_position_smoothing": px4}


def square(seed: int) -> dict:
    f, fig = fly_pattern("square", seed=seed)
    track = f.recorder.array()
    t0, t1 = f.phases["square"]
    w = (track[:, 0] >= t0) & (track[:, 0] <= t1)
    ours = {"tracking_rms_m": round(fig["square"]["horizontal_rms_m"], 4),
            "max_tilt_deg": round(math.degrees(float(true_tilt(track)[w].max())), 2),
            "duration_s": round(t1 - t0, 2)}
    # the same 2 m/s polyline (position + velocity feed-forward), from its start, three laps
    corners = np.array([(0, 0), (10, 0), (10, 10), (0, 10), (0, 0)], float)
    lap = 40.0 / 2.0

    def reference(t):
        s = (t % lap) * 2.0
        i = min(int(s // 10), 3)
        u = (corners[i + 1] - corners[i]) / 10.0
        return corners[i] + u * (s - 10 * i), u * 2.0
    t, pos, tilt, sp = px4_cascade(reference, 0.004, 3 * lap, f.vehicle.params)
    px4 = {"tracking_rms_m": round(float(np.sqrt(np.mean(np.sum((pos - sp) ** 2, axis=1)))), 4),
           "max_tilt_deg": round(math.degrees(float(tilt.max())), 2), "duration_s": 3 * lap}
    return {"ours": ours, "px4_cascade_point_mass": px4}


def hover(seed: int) -> dict:
    f, fig = fly_pattern("hover", seed=seed)
    return {"ours": {"horizontal_rms_m": round(fig["hover"]["horizontal_rms_m"], 4),
                     "vertical_rms_m": round(fig["hover"]["vertical_rms_m"], 4),
                     "duration_s": 30.0},
            "px4": "no control-law reference: hover error is set by estimation and noise"}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    out = {"offboard_step_10m": offboard_step(args.seed), "auto_goto_10m": auto_goto(args.seed),
           "square": square(args.seed), "hover": hover(args.seed)}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
