"""Numba, when it is installed: one way to compile a kernel, and the finiteness check that guards
every compiled call. Without numba everything here falls back to NumPy."""

from __future__ import annotations

import math

try:  # numba is an optional extra
    import numba
except ImportError:  # pragma: no cover - exercised where numba is absent
    numba = None

AVAILABLE = numba is not None


def compile_kernel(function, **options):
    """``numba.njit`` with an on-disk cache where numba can place one, without it otherwise: a HOME
    or a site-packages that cannot be written must not stop ``import exosmc`` (it only costs the
    compilation at each start). Returns ``function`` unchanged without numba."""
    if not AVAILABLE:
        return function
    try:
        return numba.njit(cache=True, **options)(function)
    except (RuntimeError, OSError):  # "cannot cache function ...: no locator available"
        return numba.njit(cache=False, **options)(function)


def _all_finite(arrays) -> bool:
    for array in arrays:
        for value in array:
            if not value - value == 0.0:  # NaN and +-inf give NaN
                return False
    return True


def _all_finite_numpy(arrays) -> bool:
    total = 0.0
    for array in arrays:
        total += float(array @ array)
    if math.isfinite(total):
        return True
    # inf or NaN, or finite values beyond 1e154 whose squares overflow: look closer
    return all(bool(math.isfinite(float(v))) for array in arrays for v in array)


#: all_finite(tuple of C-contiguous float64 1-D arrays) -> bool; about 1 microsecond for five 7-vectors with numba.
all_finite = compile_kernel(_all_finite) if AVAILABLE else _all_finite_numpy
