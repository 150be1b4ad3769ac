"""`froshe` console script: one entry point, one subcommand per job, each in a module of its own
(`fly`, `sitl`, `explore`, `gs`, `replay`, `bench`); `options` holds what they share. The CLI
and the harness are the only code that joins the flight software, the simulated world and
the mission side, and each subcommand imports its side only when it runs."""
from __future__ import annotations

import argparse
import sys
import warnings

from froshe_flight.mavlink.streams import software_version
from froshe_flight.cli import bench, explore, fly, gs, replay, sitl
from froshe_flight.cli.options import (EXIT_COMPLETED, EXIT_INCOMPLETE, EXIT_INVALID, EXIT_USAGE,
                                       STRATEGIES, Formatter, UsageError, outcome_code)
from froshe_flight.errors import FlightCoreError

__all__ = ["EXIT_COMPLETED", "EXIT_INCOMPLETE", "EXIT_INVALID", "EXIT_USAGE", "STRATEGIES", "build_parser",
           "main", "outcome_code"]


EPILOG = """exit status:
  0    completed (explore/gs: the explored target reached, every vehicle landed)
  1    an unexpected failure (a bug; the traceback says where)
  2    usage or input error, nothing flown (argparse's code; the message names the option,
       file or field and its allowed range)
  3    ran but did not complete (time cap, abort, lost link, a vehicle that never
       connected or ended in the air or armed, a scripted flight that timed out); the
       reason is printed and in the record
  4    invalid (explore/gs): a vehicle took no part in the exploration (e.g. its take-off
       failed), so the run is one of a smaller fleet; the record says which and why
  130  interrupted by SIGINT (Ctrl-C), 143 by SIGTERM: the vehicles were landed (or, after
       a second signal, left to their failsafe) and the partial record is marked
       "interrupted": true"""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        """A usage error in one line (argparse's exit code 2), with where to read more."""
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="froshe", description="`froshe` console script: one entry point, one subcommand per job.",
                     epilog=EPILOG, formatter_class=Formatter)
    parser.add_argument("--version", action="version", version=f"%(prog)s {software_version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    for command in (fly, sitl, explore, gs, replay, bench):
        command.add(sub)
    return parser


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    print(f"froshe: {message}", file=file or sys.stderr)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, rest = parser.parse_known_args(argv)
    if args.command == "bench":
        args.args = rest                              # the benchmark's own options
    elif rest:
        parser.error(f"unrecognized arguments: {' '.join(rest)}")
    warnings.showwarning = _one_line_warning
    try:
        return args.func(args)
    except (FlightCoreError, UsageError) as exc:
        print(f"froshe: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:              # outside a run loop (that lands and records first)
        print("froshe: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:                 # mid-run: disk full, a folder removed under us
        print(f"froshe: error: {exc}", file=sys.stderr)
        return 1
