"""Compiled per-tick numerics: the one place that says how a kernel is compiled.

Kernels are small pure functions over float64 arrays and scalars with a typed signature,
compiled ahead of their first call and cached on disk (numba `cache=True`: beside the
module, or in NUMBA_CACHE_DIR / the user's cache when the install is read-only), so only the
first run after an install pays for compiling. No fast-math: a kernel computes exactly what
the same expression computes in Python (IEEE double, same order), so a run stays
reproducible bit for bit.
"""
from __future__ import annotations

import numba


def kernel(signature: str):
    """Compile the decorated function for `signature` (numba's type syntax)."""
    return numba.njit(signature, cache=True, nogil=True, fastmath=False, error_model="python")
