"""Elementwise ``exp`` and ``pow`` through the C library, for tables computed in Python.

NumPy picks its ``exp``, ``log`` and ``power`` loops by the CPU: on one with AVX-512 they are
SIMD approximations that differ from the C library's in the last bit for about one value in
twenty (``x ** 3`` for one in four), elsewhere they are the C library's. A reference or a funnel
computed with them had other bits on another machine, and a sliding-mode loop makes a last bit
a visible digit (the FTSMC's torque peak on ``compare``: 27.948 or 27.961 N m by the CPU). The
compiled kernels call the C library (``math.exp`` in Numba); these do too, so a table and the
kernel that shares its formula agree, on every machine. Where NumPy would return inf or NaN
(an overflow, a negative base to a fractional power) these raise, as ``math`` does: nothing
non-finite reaches a table silently.
"""

from __future__ import annotations

import math

import numpy as np

_exp = np.frompyfunc(math.exp, 1, 1)
_pow = np.frompyfunc(math.pow, 2, 1)


def exp(x) -> np.ndarray | float:
    """e^x elementwise by the C library's ``exp``; a float for a scalar, else an array of x's shape."""
    return _as_float(_exp(np.asarray(x, dtype=float)))


def power(x, p) -> np.ndarray | float:
    """x^p elementwise (broadcast) by the C library's ``pow``."""
    return _as_float(_pow(np.asarray(x, dtype=float), np.asarray(p, dtype=float)))


def _as_float(value):
    return float(value) if np.ndim(value) == 0 else np.asarray(value, dtype=float)
