"""`froshe bench`: each benchmark owns its options; imported only when run."""
from __future__ import annotations

import argparse

from froshe_flight.cli.options import Formatter


def _bench(args: argparse.Namespace) -> int:
    # each benchmark owns its options (`froshe bench paper --help`); imported only when run
    from importlib import import_module
    return import_module(f"benchmarks.{args.bench}").main(args.args, prog=f"froshe bench {args.bench}")


def add(sub) -> None:
    """`froshe bench`: its options."""
    bench = sub.add_parser("bench", help="benchmarks: the paper's comparison grid, speed",
                           formatter_class=Formatter)
    benches = bench.add_subparsers(dest="bench", required=True)
    for name, text in (("paper", "the paper's grid: resumable, local processes or a Dask cluster, "
                                 "the paper's figures and a Markdown table"),
                       ("speed", "real-time factor of froshe explore for 1, 3, 10 UAVs next to bare JSBSim")):
        benches.add_parser(name, help=text, add_help=False).set_defaults(func=_bench)

