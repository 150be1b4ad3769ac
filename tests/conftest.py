"""Test set-up: headless plotting, and a private network for the whole session.

The real-client tests bind PX4 SITL's UDP ports (14540, 14550, 14580, 18570 ...) exclusively,
as `froshe sitl` does. So that another suite or a `froshe sitl` running on the same machine
cannot make them fail (or be disturbed by them), the session re-runs itself in a network
namespace of its own with only a loopback interface, where the platform allows it (Linux,
root or unprivileged user namespaces). Elsewhere it runs as it is. Under pytest-xdist
(`-n 4`) each worker then leaves that network for one of its own, so two workers' tests can
bind the same PX4 ports at once.
"""
from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import sys

os.environ.setdefault("MPLBACKEND", "Agg")

_FLAG = "FROSHE_TEST_NETNS"
CLONE_NEWNET = 0x40000000


def _private_network_command() -> list[str] | None:
    if os.environ.get(_FLAG) or not sys.platform.startswith("linux") or not shutil.which("unshare"):
        return None
    base = ["unshare", "--net"] if os.geteuid() == 0 else ["unshare", "--user", "--map-root-user", "--net"]
    up = "ip link set lo up" if shutil.which("ip") else None
    if up is None or subprocess.run([*base, "sh", "-c", up], capture_output=True).returncode:
        return None
    return [*base, "sh", "-c", f'{up} && exec "$@"', "sh", sys.executable, "-m", "pytest", *sys.argv[1:]]


def _own_network_for_this_worker() -> None:
    """An xdist worker leaves the session's network for one of its own (loopback only), so
    two workers' real-client tests can bind PX4's same ports at once. Tests run in the
    worker's main thread, the one that calls unshare (network namespaces are per thread)."""
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.unshare(CLONE_NEWNET) != 0:
        raise OSError(ctypes.get_errno(), "unshare(CLONE_NEWNET) for a test worker")
    subprocess.run(["ip", "link", "set", "lo", "up"], check=True)


def pytest_configure(config):
    if hasattr(config, "workerinput"):
        if os.environ.get(_FLAG):
            _own_network_for_this_worker()
        return
    command = _private_network_command()
    if command is None or config.option.collectonly:
        return
    sys.stdout.flush()
    sys.stderr.flush()
    os.environ[_FLAG] = "1"
    os.execvp(command[0], command)
