"""What every subcommand's options share: exit codes, checked number types, output paths, the
page's options.
"""
from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

from froshe_flight.sim.world import MAX_AREA_M2, MIN_AREA_M2


EXIT_COMPLETED, EXIT_USAGE, EXIT_INCOMPLETE, EXIT_INVALID = 0, 2, 3, 4


STRATEGIES = ("froshe", "greedy", "burgard", "burgard2005", "fame")   # = missions.strategies.STRATEGY_NAMES
MAX_VEHICLES = 244                # sysid = instance + 1 stays below the ground station's 245


class UsageError(Exception):
    """A bad option or an unusable output path: one line, exit 2, nothing flown."""


def number(kind, low: float, strict: bool = False, high: float = math.inf, unit: str = ""):
    """argparse type: a finite number above `low` (and up to `high`): a vehicle count of 0, a
    NaN time cap or a 10^10 m^2 area is a usage error, not a traceback later on."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a{'n integer' if kind is int else ' number'}: {text!r}")
        if high < math.inf:
            if not ((value > low if strict else value >= low) and value <= high):   # also NaN
                raise argparse.ArgumentTypeError(f"must be within {'(' if strict else '['}{fmt(low)}, "
                                                 f"{fmt(high)}]{unit}, got {text}")
        elif not (value > low if strict else value >= low):
            raise argparse.ArgumentTypeError(f"must be {'>' if strict else '>='} {fmt(low)}, got {text}")
        elif not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be finite, got {text}")
        return value
    return parse


def fmt(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else f"{value:g}"


COUNT = number(int, 1, high=MAX_VEHICLES)
SOME_COUNT = number(int, 0, high=MAX_VEHICLES)
POSITIVE = number(float, 0, strict=True)
NON_NEGATIVE = number(float, 0)
SEED = number(int, 0, high=2 ** 32 - 1)
AREA = number(float, MIN_AREA_M2, high=MAX_AREA_M2, unit=" m^2 (the map memory limit)")
PORT = number(int, 0, high=65535)


def out_dir(path, option: str) -> Path:
    """Create the output folder now and prove it writable, so no run flies for nothing."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=p):
            pass
    except FileExistsError:
        raise UsageError(f"{option} {path}: exists and is not a folder") from None
    except OSError as exc:
        raise UsageError(f"{option} {path}: cannot write there ({exc.strerror or exc})") from None
    return p


def out_file(path, option: str) -> Path:
    p = Path(path)
    if p.is_dir():
        raise UsageError(f"{option} {path}: is a folder, give a file name")
    try:
        out_dir(p.parent, option)
    except UsageError as exc:
        raise UsageError(f"{option} {path}: its folder {str(exc).split(' ', 1)[1]}") from None
    return p


def add_web_options(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument("--web", action="store_true", help=f"serve the live ground-station page of {what}")
    parser.add_argument("--web-host", default="127.0.0.1", help="address the page binds to")
    parser.add_argument("--web-port", type=PORT, default=8765, help="its TCP port (0: any free one)")
    parser.add_argument("--web-control", action="store_true",
                        help="the page's Start / Abort buttons act (vehicles wait for Start before arming)")


def web_options(args):
    from ground_station.operator import WebOptions
    if not (args.web or args.web_control):
        return None
    return WebOptions(args.web_host, args.web_port, args.web_control)


def page_error(exc) -> UsageError:
    return UsageError(f"{exc} (choose another --web-port)")


def outcome_code(record: dict) -> int:
    """0 completed; 128 + signal when a signal interrupted it; 4 invalid (a vehicle took no
    part); 3 when it ran but did not complete."""
    import signal
    if record["completed"]:
        return EXIT_COMPLETED
    if record.get("status") == "invalid":
        return EXIT_INVALID
    sig = record.get("signal")
    return 128 + signal.Signals[sig].value if sig in signal.Signals.__members__ else EXIT_INCOMPLETE


class Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Every default shown once: appended unless the help already says it, and never for an
    option whose default is 'not given' (None) or a flag's False; the exit-status epilog kept
    as written."""

    def _get_help_string(self, action):
        text = action.help or ""
        quiet = action.default is None or action.default is False or action.default in ([], argparse.SUPPRESS)
        if "default" in text or quiet or not action.option_strings:
            return text
        return super()._get_help_string(action)
