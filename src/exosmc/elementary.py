"""The hyperbolic tangent in plain IEEE arithmetic, so that W runs side by side take it in vector
instructions (:mod:`exosmc.simd`) with each lane the bits of one run alone.

The method is fdlibm's (Sun Microsystems, 1993): tanh from expm1, expm1 by a reduction by ln 2 and
a rational approximation on [-0.35, 0.35], then a scaling back chosen by the multiple of ln 2. The
GNU C library's generic ``tanh`` and ``expm1`` compute exactly that, one IEEE operation for one, so
on a machine whose ``tanh`` is that code (glibc on x86-64 before its FMA variants of these two, in
2.41) these are the bits of ``math.tanh``: the kernels moved to it and no number moved. Elsewhere
(another C library, an FMA build) they are still the bits here, where the C library's would differ.

Written with per-lane selections (:func:`~exosmc.simd.where_positive`) where fdlibm branches: every
branch is computed, and each lane takes its own. The same source runs compiled on floats, compiled
on vectors, and interpreted on floats or on NumPy arrays (a lane array's rows).
"""

from __future__ import annotations

import struct

from numba.core import types
from numba.core.extending import overload

from exosmc.simd import float64xW, magnitude, multiply_add, times_power_of_two, truncated, where_positive


def _double(bits: int) -> float:
    """The float64 of the IEEE bit pattern ``bits``."""
    return struct.unpack("<d", struct.pack("<Q", bits))[0]


#: ln 2 in two parts: the first has 32 bits, so k LN2_HI is exact for |k| < 2^20.
LN2_HI, LN2_LO = _double(0x3FE62E42FEE00000), _double(0x3DEA39EF35793C76)
INV_LN2 = _double(0x3FF71547652B82FE)
#: The rational approximation's coefficients, scaled by 2^i (fdlibm's Q1..Q5): R1(z) of the method.
Q1, Q2, Q3 = _double(0xBFA11111111110F4), _double(0x3F5A01A019FE5585), _double(0xBF14CE199EAADBB7)
Q4, Q5 = _double(0x3ED0CFCA86E65239), _double(0xBE8AFDB76E09C32D)
#: Where the reduction starts: |u| from here (about 0.5 ln 2) is reduced; below THREE_HALVES_LN2
#: (about 1.5 ln 2) by exactly +-ln 2. Both are fdlibm's thresholds on the high word of |u|.
HALF_LN2, THREE_HALVES_LN2 = _double(0x3FD62E4300000000), _double(0x3FF0A2B200000000)
#: About 56 ln 2: expm1(u) for u at or below -SATURATION is -1 (e^u under half an ulp of 1).
SATURATION = _double(0x4043687A00000000)
#: tanh(x) = x for |x| under this (x (1 + x) rounds to x); and +-1 from TANH_ONE on.
TANH_TINY, TANH_ONE = 2.0**-55, 22.0


def expm1(u):
    """e^u - 1 for a finite u below 709.78 (where e^u overflows), per lane: fdlibm's method, with
    its error under one ulp. Beyond that domain a lane gets some number: callers keep to it."""
    au = magnitude(u)
    # u = k ln2 + x + c: k 0 near 0, +-1 by u's sign up to 1.5 ln 2, else rounded half away from zero
    k = truncated(INV_LN2 * u + where_positive(u, 0.5, -0.5))
    k = where_positive(THREE_HALVES_LN2 - au, where_positive(u, 1.0, -1.0), k)
    k = where_positive(HALF_LN2 - au, 0.0, k)
    hi = u - k * LN2_HI
    lo = k * LN2_LO
    x = hi - lo
    c = (hi - x) - lo
    hfx = 0.5 * x
    hxs = x * hfx
    h2 = hxs * hxs
    r1 = multiply_add(h2 * h2, multiply_add(hxs, Q5, Q4),
                      multiply_add(h2, multiply_add(hxs, Q3, Q2), multiply_add(hxs, Q1, 1.0)))
    t = multiply_add(-r1, hfx, 3.0)
    e = hxs * ((r1 - t) / multiply_add(-x, t, 6.0))
    at_zero = x - multiply_add(x, e, -hxs)  # k = 0: c is 0
    e = multiply_add(x, e - c, -c) - hxs
    minus_one = 0.5 * (x - e) - 0.5
    plus_one = where_positive(-0.25 - x, -2.0 * (e - (x + 0.5)), 1.0 + 2.0 * (x - e))
    far = times_power_of_two(1.0 - (e - x), k) - 1.0  # k <= -2 or k > 56: 2^k (1 - (e - x)) - 1
    near = times_power_of_two((1.0 - times_power_of_two(1.0, -k)) - (e - x), k)  # 2 <= k < 20
    middle = times_power_of_two((x - (e + times_power_of_two(1.0, -k))) + 1.0, k)  # 20 <= k <= 56
    out = where_positive(k - 56.5, far, middle)
    out = where_positive(19.5 - k, near, out)
    out = where_positive(1.5 - k, far, out)
    out = where_positive(1.5 - magnitude(k), where_positive(k, plus_one, minus_one), out)
    out = where_positive(0.5 - magnitude(k), at_zero, out)
    return where_positive(u + SATURATION, out, -1.0)


def hyperbolic_tangent(x):
    """tanh(x) (per lane for a vector): x itself below 2^-55 in magnitude, -t / (t + 2) with
    t = expm1(-2|x|) below 1, 1 - 2 / (t + 2) with t = expm1(2|x|) below 22, 1 from there on (at
    inf too), with x's sign; NaN for NaN."""
    a = magnitude(x)
    below_one = 1.0 - a
    below_saturation = TANH_ONE - a
    u = where_positive(below_saturation, where_positive(below_one, -2.0 * a, 2.0 * a), 0.0)  # NaN: 0
    t = expm1(u)
    z = where_positive(below_one, -t / (t + 2.0), 1.0 - 2.0 / (t + 2.0))
    z = where_positive(below_saturation, z, where_positive(a, 1.0, a))  # NaN stays NaN
    z = where_positive(-x, -z, z)
    return where_positive(TANH_TINY - a, x, z)


def _takes(x) -> bool:
    return x == float64xW or isinstance(x, (types.Float, types.Integer))


# Compiled, each is its own source again (one implementation), typed for floats and vectors.
overload(expm1)(lambda u: expm1 if _takes(u) else None)
overload(hyperbolic_tangent)(lambda x: hyperbolic_tangent if _takes(x) else None)

__all__ = ["expm1", "hyperbolic_tangent"]
