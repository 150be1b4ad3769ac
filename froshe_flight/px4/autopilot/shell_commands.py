"""The commands of the MAVLink shell, each printing what PX4's own prints (ver, param,
commander, listener, ekf2, logger, top, help).

A command is `name(ap, args) -> (text, return code)`. pxh's wording is kept for an unknown
command and for a failed one. Where PX4 prints a figure this stack does not measure (perf
counters, build ids) the line is left out rather than filled with a made-up value.
"""
from __future__ import annotations

import math
import platform
import shlex
import time
from pathlib import Path

from froshe_flight.mavlink.dialect import mavlink as M
from froshe_flight.errors import ParamError
from froshe_flight.mavlink.streams import FLIGHT_SW_VERSION, software_version, vehicle_uid
from froshe_flight.px4.logger.topics import TOPICS
from froshe_flight.px4.modes import MODE_NAMES, Px4Mode


def run_line(ap, line: str) -> str:
    """One line typed at `pxh> `: the command's output (pxh's messages included)."""
    try:
        words = shlex.split(line)
    except ValueError:
        words = line.split()
    if not words:
        return ""
    name, args = words[0], words[1:]
    command = COMMANDS.get(name)
    if command is None:
        return f"Invalid command: {name}\ntype 'help' for a list of commands\n"
    try:
        text, code = command(ap, args)
    except Exception as exc:                   # a shell command must never stop the vehicle
        text, code = f"ERROR [{name}] {type(exc).__name__}: {exc}\n", 1
    if code != 0:
        text += f"Command '{name}' failed, returned {code}.\n"
    return text


def log_line(level: str, module: str, text: str) -> str:
    """PX4's console line (px4_log.cpp, no colours on a pipe): `INFO  [commander] text`."""
    return f"{level:<5} [{module}] {text}\n"


def _info(module: str, text: str) -> str:
    return log_line("INFO", module, text)


def _error(module: str, text: str) -> str:
    return log_line("ERROR", module, text)


# --- ver ---------------------------------------------------------------------------------
def _version_text(v: int) -> str:
    major, minor, patch, kind = v >> 24, (v >> 16) & 0xFF, (v >> 8) & 0xFF, v & 0xFF
    return f"Release {major}.{minor}.{patch} ({v})" if kind == 255 else \
        f"{major}.{minor}.{patch} {kind:x} ({v})"


def _os_version() -> str:
    numbers = [int(x) if x.isdigit() else 0
               for x in platform.release().split("-")[0].split(".")[:3]]
    numbers += [0] * (3 - len(numbers))
    return _version_text((numbers[0] << 24) | (numbers[1] << 16) | (numbers[2] << 8) | 255)


def _build_datetime() -> str:
    """The installed package's build time (its files' time), as __DATE__ __TIME__ prints."""
    stamp = Path(__file__).stat().st_mtime
    return time.strftime("%b %e %Y %H:%M:%S", time.gmtime(stamp))


def ver(ap, args):
    lines = {
        "hw": "HW arch: PX4_SITL",
        "git": f"FW git-hash: froshe-flight {software_version()}",
        "version": f"FW version: {_version_text(FLIGHT_SW_VERSION)}",
        "os": f"OS: {platform.system()}\nOS version: {_os_version()}",
        "bdate": f"Build datetime: {_build_datetime()}",
        "uri": "Build uri: localhost",
        "toolchain": f"Toolchain: {platform.python_implementation()} {platform.python_version()}",
        "uid": f"PX4GUID: {vehicle_uid(ap):016x}",
        "mcu": "UNKNOWN MCU",
    }
    if not args or args[0] not in (*lines, "all"):
        return ("Usage: ver <command>\n  " + "\n  ".join((*lines, "all")) + "\n", 1)
    keys = lines if args[0] == "all" else (args[0],)
    return "".join(lines[k] + "\n" for k in keys), 0


# --- param ------------------------------------------------------------------------------
def _param_value(value) -> str:
    return f"{value:d}" if isinstance(value, int) else f"{value:4.4f}"


def _param_flag(ap, name: str) -> str:
    return " " if ap.params[name] == ap.param_server.defaults[name] else "+"   # saved at once


def param(ap, args):
    names = ap.param_server.names
    if not args or args[0] not in ("show", "set"):
        return "Usage: param show [-c] [pattern]\n       param set NAME VALUE\n", 1
    if args[0] == "show":
        rest = args[1:]
        changed_only = "-c" in rest
        rest = [a for a in rest if a != "-c"]
        pattern = rest[0].upper() if rest else "*"
        prefix = pattern[:-1] if pattern.endswith("*") else None
        out = ["Symbols: x = used, + = saved, * = unsaved\n"]
        for index, name in enumerate(names):
            if (name != pattern) if prefix is None else not name.startswith(prefix):
                continue
            flag = _param_flag(ap, name)
            if changed_only and flag == " ":
                continue
            out.append(f"x {flag} {name} [{index},{index}] : {_param_value(ap.params[name])}\n")
        out.append(f"\n {len(names)}/{len(names)} parameters used.\n")
        return "".join(out), 0
    if len(args) < 3:
        return _error("param", "not enough arguments.\nTry 'param set NAME 3 [fail]'"), 1
    name = args[1].upper()
    if name not in ap.params:
        return _error("param", f"Parameter {args[1]} not found."), 1 if "fail" in args[3:] else 0
    before = ap.params[name]
    try:
        value = float(args[2])
        ap.params.set(name, int(value) if ap.params.definition(name).type == "int32" and
                      value.is_integer() else value, "param set")
    except (ValueError, ParamError) as exc:
        return _error("param", str(exc)), 1
    ap.param_server.save()
    ap.param_server.broadcast(name)
    if ap.params[name] == before:
        return "", 0
    return (f"{_param_flag(ap, name)} {name}: curr: {_param_value(before)} -> new: "
            f"{_param_value(ap.params[name])}\n", 0)


# --- commander ---------------------------------------------------------------------------
def commander(ap, args):
    c = ap.commander
    if not args or args[0] not in ("status", "arm", "disarm", "takeoff", "land", "mode"):
        return "Usage: commander {status|arm [-f]|disarm [-f]|takeoff|land|mode <mode>}\n", 1
    force = "-f" in args[1:]
    if args[0] == "status":
        return (_info("commander", "Armed" if c.armed else "Disarmed")
                + _info("commander", f"navigation mode: {MODE_NAMES.get(c.mode, c.mode.label)}")
                + _info("commander", "user intended navigation mode: "
                        f"{MODE_NAMES.get(c.intended_mode, c.intended_mode.label)}")
                + _info("commander", f"in failsafe: {'yes' if c.failsafe else 'no'}")), 0
    # PX4's commander sends itself the vehicle command and returns: the answer is the
    # commander's own console message, not the return code
    if args[0] == "arm":
        c.arm(force=force)
    elif args[0] == "disarm":
        c.disarm(force=force, reason="Disarmed by shell command")
    elif args[0] == "takeoff":
        c.takeoff(math.nan)
    elif args[0] == "land":
        c.land()
    else:
        mode = _MODE_WORDS.get(args[1] if len(args) > 1 else "")
        if mode is None:
            return _error("commander", f"argument {' '.join(args[1:])} unsupported."), 1
        c.set_mode(mode)
    return "", 0


_MODE_WORDS = {"manual": Px4Mode.MANUAL, "altctl": Px4Mode.ALTCTL, "posctl": Px4Mode.POSCTL,
               "auto:mission": Px4Mode.AUTO_MISSION, "auto:loiter": Px4Mode.AUTO_LOITER,
               "auto:rtl": Px4Mode.AUTO_RTL, "auto:takeoff": Px4Mode.AUTO_TAKEOFF,
               "auto:land": Px4Mode.AUTO_LAND, "acro": Px4Mode.ACRO,
               "offboard": Px4Mode.OFFBOARD, "stabilized": Px4Mode.STABILIZED}


# --- listener ----------------------------------------------------------------------------
def _field_text(kind: str, name: str, value, now_us: int) -> str:
    base = kind.split("[")[0]
    if name == "timestamp":
        return f"{value} ({(now_us - value) / 1e6:.6f} seconds ago)"
    if name == "timestamp_sample":
        return f"{value} ({now_us - value} us before timestamp)"
    if base == "bool":
        return "True" if value else "False"
    if base in ("float", "double"):
        fmt = "{:.5f}" if base == "float" else "{:.6f}"
        if "[" in kind:
            text = "[" + ", ".join(fmt.format(v) for v in value) + "]"
            if name in ("q", "q_d") or name.startswith("q_"):
                text += _euler_text(value)
            return text
        return fmt.format(value)
    return str(list(value) if "[" in kind else value)


def _euler_text(q) -> str:
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return f" (Roll: {math.degrees(roll):.1f} deg, Pitch: {math.degrees(pitch):.1f} deg, " \
           f"Yaw: {math.degrees(yaw):.1f} deg)"


def _unflatten(fields, values):
    """The topic's flat record grouped per field (arrays as lists)."""
    out, k = [], 0
    for kind, name in fields:
        if "[" in kind:
            n = int(kind.split("[")[1].rstrip("]"))
            out.append((kind, name, list(values[k:k + n])))
            k += n
        else:
            out.append((kind, name, values[k]))
            k += 1
    return out


def listener(ap, args):
    if not args:
        return "Usage: listener <topic_name>\n", 1
    topic = TOPICS.get(args[0])
    if topic is None:
        return f"Topic {args[0]} did not match any known topics\n", -1
    values = topic.build(ap)
    if values is None:
        return "never published\n", 0
    now = ap.clock.time_us
    lines = [f"\nTOPIC: {topic.name}\n", f" {topic.name}\n"]
    for kind, name, value in _unflatten(topic.fields, values):
        lines.append(f"    {name}: {_field_text(kind, name, value, now)}\n")
    return "".join(lines), 0


# --- ekf2, logger, top, help -------------------------------------------------------------
def ekf2(ap, args):
    if args[:1] != ["status"]:
        return "Usage: ekf2 {status}\n", 1
    fc = ap.fc
    st = fc.ekf.status
    dt = ap.clock.dt_s * fc.rates.ekf_propagate
    return (f"\nekf2:0 EKF dt: {dt:.4f}s, attitude: {int(st.attitude_ok)}, "
            f"local position: {int(st.gps_fusing)}, "
            f"global position: {int(fc.ekf.origin is not None and st.gps_fusing)}\n"), 0


def logger(ap, args):
    if args[:1] != ["status"]:
        return "Usage: logger {status}\n", 1
    log = ap.logger
    if log is None:
        return _info("logger", "not running"), 1
    out = _info("logger", "Running in mode: file")
    w = log.writer
    if w is None:
        return out + _info("logger", "Not logging"), 0
    written = w.bytes_written
    elapsed_s = max((ap.clock.time_us - w.start_us) / 1e6, 1e-6)
    size = f"{written / 2**20:4.2f} MiB" if written >= 0.1 * 2**20 else f"{written / 1024:4.2f} KiB"
    out += (_info("logger", "Full File Logging Running:")
            + _info("logger", f"Log file: {w.path}")
            + _info("logger", f"Wrote {size} (avg {written / 1024 / elapsed_s:.2f} KiB/s)")
            + _info("logger", "Since last status: dropouts: 0 (max len: 0.000 s)"))
    return out, 0


def top(ap, args):
    """PX4 SITL on Linux has no load table (print_load.cpp); `top` says so, as PX4's does."""
    return "\033[2J\n\033[H\033[KTOP NOT IMPLEMENTED ON LINUX, QURT, WINDOWS (ONLY ON NUTTX, APPLE)\n", 0


def help_(ap, args):
    return "Builtin Commands:\n" + "".join(f"  {name}\n" for name in sorted(COMMANDS)), 0


COMMANDS = {"ver": ver, "param": param, "commander": commander, "listener": listener,
            "ekf2": ekf2, "logger": logger, "top": top, "help": help_}
SEVERITY_LEVEL = {M.MAV_SEVERITY_EMERGENCY: "PANIC", M.MAV_SEVERITY_ALERT: "ERROR",
                  M.MAV_SEVERITY_CRITICAL: "ERROR", M.MAV_SEVERITY_ERROR: "ERROR",
                  M.MAV_SEVERITY_WARNING: "WARN", M.MAV_SEVERITY_NOTICE: "INFO",
                  M.MAV_SEVERITY_INFO: "INFO", M.MAV_SEVERITY_DEBUG: "DEBUG"}
