"""What the compiled kernels cost at start-up: the first run after an install compiles them and
writes numba's cache; every later run loads them from it.

    python benchmarks/cold_start.py [--repeat 3] [--json PATH]

Each figure is a fresh interpreter importing every module that defines a kernel (what any
`froshe` command that flies does first), timed from outside: `cold` with this install's
kernel cache removed first, `warm` with it in place, `no kernels` with numba's JIT switched
off (NUMBA_DISABLE_JIT=1: the same imports, the kernels left as Python functions), and
`python`, `numba` an empty interpreter and one importing numba alone. Compiling costs
cold - warm once; a warm start costs warm - no kernels, plus numba's own import. The cache
is left warm.
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

PACKAGES = ("froshe_flight", "missions", "ground_station")
MARKER = "from froshe_flight.jit import kernel"


def kernel_modules() -> list[str]:
    """Dotted names of the modules that define kernels (they import the decorator)."""
    names = []
    for pkg in PACKAGES:
        root = Path(importlib.util.find_spec(pkg).origin).parent
        for path in sorted(root.rglob("*.py")):
            if MARKER in path.read_text(encoding="utf-8"):
                rel = path.relative_to(root.parent).with_suffix("")
                names.append(".".join(rel.parts))
    return names


def cache_files(modules: list[str]) -> list[Path]:
    """numba's cache of these modules: index (.nbi) and object (.nbc) files in __pycache__,
    or under NUMBA_CACHE_DIR when the install is read-only."""
    import numba.core.config as config
    files = []
    for name in modules:
        src = Path(importlib.util.find_spec(name).origin)
        stem = src.stem
        dirs = [src.parent / "__pycache__"]
        if config.CACHE_DIR:
            dirs.append(Path(config.CACHE_DIR))
        for d in dirs:
            if d.is_dir():
                files += [p for p in d.rglob(f"{stem}.*") if p.suffix in (".nbi", ".nbc")]
    return files


def timed_import(code: str, **env) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, env=os.environ | env)
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3, help="runs per figure, the median kept")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    modules = kernel_modules()
    if not modules:
        print("no module defines a kernel")
        return 1
    ours = "; ".join(f"import {m}" for m in modules)
    figures = {"python": [], "numba": [], "no kernels": [], "cold": [], "warm": []}
    for _ in range(args.repeat):
        figures["python"].append(timed_import("pass"))
        figures["numba"].append(timed_import("import numba"))
        figures["no kernels"].append(timed_import(ours, NUMBA_DISABLE_JIT="1"))
        for f in cache_files(modules):
            f.unlink()
        figures["cold"].append(timed_import(ours))
        figures["warm"].append(timed_import(ours))
    med = {k: statistics.median(v) for k, v in figures.items()}
    n_files = len(cache_files(modules))
    print(f"{len(modules)} modules define kernels; numba's cache of them: {n_files} files")
    print(f"{'start':12s} {'s (median of ' + str(args.repeat) + ')':>18s}   runs")
    for k, v in figures.items():
        print(f"{k:12s} {med[k]:18.2f}   " + ", ".join(f"{x:.2f}" for x in v))
    print(f"compiling adds {med['cold'] - med['warm']:.2f} s to the first run after an install; a warm "
          f"start adds {med['warm'] - med['no kernels']:.2f} s loading the cached kernels "
          f"(numba's own import: {med['numba'] - med['python']:.2f} s)")
    if args.json:
        from ground_station.report import write_json_atomic
        write_json_atomic(args.json, {"modules": modules, "runs_s": figures, "median_s": med})
    return 0


if __name__ == "__main__":
    sys.exit(main())
