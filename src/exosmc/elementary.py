"""Elementary functions in plain IEEE arithmetic, so that W runs side by side take them in vector
instructions (:mod:`exosmc.simd`) with each lane the bits of one run alone: the hyperbolic tangent
(and the expm1 it is made of) and the sine and cosine of one angle.

Each follows, one IEEE operation for one, the code the GNU C library runs for it on an x86-64 CPU
with FMA and AVX2, where its own dispatch picks its FMA builds (read off glibc 2.36's machine
code): fdlibm's tanh and expm1 (Sun Microsystems, 1993) and the IBM Accurate Mathematical
Library's sincos (glibc's ``s_sin.c``), with a fused multiply-add (:func:`~exosmc.simd.multiply_add`)
wherever that build has one. So on such a machine these are the bits of ``math.tanh``,
``math.sin`` and ``math.cos``: the kernels moved to them and no number moved. Elsewhere (another
C library, a CPU without FMA, where the C library takes its other builds) they are still the
bits here, where the C library's would differ. The one difference from that
code: the sincos method's table (sin and cos of i/128 in two parts) is computed here, to 60
digits, and 17 of its 440 low parts differ from the C library's by one unit of their last place
(about 1e-33), which would move a result only if it lay that close to a rounding boundary (none of
the 2.7 million angles checked).

Written with per-lane selections (:func:`~exosmc.simd.where_positive`) where those branch: every
branch is computed, and each lane takes its own. The same source runs compiled on floats, compiled
on vectors, and interpreted on floats or on NumPy arrays (a lane array's rows).
"""

from __future__ import annotations

import struct
from decimal import Decimal, localcontext

import numpy as np
from numba.core import types
from numba.core.extending import overload

from exosmc.simd import (any_positive, cosine, float64xW, lookup, magnitude, multiply_add, sine, times_power_of_two,
                         truncated, where_positive)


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


#: sincos's ranges of |x| (the high words it compares): x itself and 1 below TINY_ANGLE; the two
#: kernels on x below SMALL_ANGLE; on pi/2 - |x| below MIDDLE_ANGLE; on x reduced by multiples of
#: pi/2 below LARGE_ANGLE (about 105414350); the C library's functions beyond.
TINY_ANGLE, SMALL_ANGLE = 2.0**-27, _double(0x3FEB600000000000)
MIDDLE_ANGLE, LARGE_ANGLE = _double(0x400368FD00000000), _double(0x419921FB00000000)
#: pi/2 in two parts; 2/pi; 1.5 2^52, which rounds a sum to an integer; pi/2 in four parts for the
#: reduction (MP1, MP2 short, so that their multiples by the quadrant's count are exact).
HP0, HP1, HPINV, TOINT = _double(0x3FF921FB54442D18), _double(0x3C91A62633145C07), _double(0x3FE45F306DC9C883), \
    _double(0x4338000000000000)
MP1, MP2, PP3, PP4 = _double(0x3FF921FB58000000), _double(0xBE4DDE973C000000), _double(0xBC8CB3B398000000), \
    _double(0xBACD747F23E32ED7)
#: 1.5 2^45: |a| + BIG rounds |a| to a multiple of 1/128, the table's step.
BIG = _double(0x42C8000000000000)
#: The kernels' polynomials: sin(x) - x and cos(x) - 1 near a table point, and sin's Taylor series
#: (below TAYLOR_ANGLE, where the table is not used).
SN3, SN5 = _double(0xBFC5555555555515), _double(0x3F811110E829872F)
CS2, CS4, CS6 = 0.5, _double(0xBFA5555555555535), _double(0x3F56C16BEDD9E239)
S1, S2, S3 = _double(0xBFC5555555555555), _double(0x3F81111111110ECE), _double(0xBF2A01A019DB08B8)
S4, S5 = _double(0x3EC71DE27B9A7ED9), _double(0xBE5ADDFFC2FCDF59)
TAYLOR_ANGLE = _double(0x3FC020C49BA5E354)
#: Points of the table: i/128 for i < TABLE_POINTS (|a| < 0.86 after the ranges' reductions).
TABLE_POINTS = 110
#: Below this, |x| is finite (a larger one is inf).
LARGEST = 1.7976931348623157e308


def _sincos_table() -> np.ndarray:
    """(4 TABLE_POINTS,) float64, read-only: for each i, sin(i/128), what that double leaves out
    of it (the nearest double), cos(i/128) and its remainder; the series summed to 60 digits."""
    out = []
    with localcontext() as context:
        context.prec = 60
        for i in range(TABLE_POINTS):
            x = Decimal(i) / 128
            sums = []
            for first, start in ((x, 1), (Decimal(1), 0)):  # sin: x - x^3/3! ...; cos: 1 - x^2/2! ...
                term, total, k = first, first, start
                while abs(term) > Decimal(10) ** -58:
                    term = -term * x * x / ((k + 1) * (k + 2))
                    total, k = total + term, k + 2
                sums.append(total)
            for total in sums:
                head = float(total)
                out += [head, float(total - Decimal(head))]
    table = np.array(out)
    table.flags.writeable = False
    return table


SINCOS_TABLE = _sincos_table()


def _kernels(a, da):
    """(sin(a + da), cos(a + da)) for |a| < 0.86 (the method's do_sin and do_cos, a table point
    and its polynomials; sin by its Taylor series below TAYLOR_ANGLE)."""
    aa = magnitude(a)
    base = (BIG + aa) - BIG  # |a| to the table's step
    xr = aa - base
    i = 512.0 * base  # 4 entries a point
    sn, ssn = lookup(SINCOS_TABLE, i), lookup(SINCOS_TABLE, i + 1.0)
    cs, ccs = lookup(SINCOS_TABLE, i + 2.0), lookup(SINCOS_TABLE, i + 3.0)
    # sine, from the table point: sin(p + x) = sin p cos x + cos p sin x
    dx = where_positive(a, da, -da)
    xx = xr * xr
    s = multiply_add(xr * xx, multiply_add(xx, SN5, SN3), dx) + xr
    c = multiply_add(xr, dx, xx * multiply_add(multiply_add(xx, CS6, CS4), xx, CS2))
    near = sn + multiply_add(cs, s, multiply_add(-sn, c, multiply_add(s, ccs, ssn)))
    sine_a = where_positive(a, magnitude(near), -magnitude(near))
    taylor = TAYLOR_ANGLE - aa
    if any_positive(taylor):  # sine, near zero: a - a^3/3! + ... + (1 - a^2) da / 2
        xx = a * a
        poly = multiply_add(multiply_add(multiply_add(multiply_add(xx, S5, S4), xx, S3), xx, S2), xx, S1)
        sine_a = where_positive(taylor, a + multiply_add(xx, multiply_add(poly, a, -(0.5 * da)), da), sine_a)
    # cosine, from the table point: cos(p + x) = cos p cos x - sin p sin x
    x = xr + where_positive(-a, -da, da)
    xx = x * x
    s = multiply_add(x * xx, multiply_add(xx, SN5, SN3), x)
    c = xx * multiply_add(multiply_add(xx, CS6, CS4), xx, CS2)
    cosine_a = cs + multiply_add(-sn, s, multiply_add(-cs, c, multiply_add(-s, ssn, ccs)))
    return sine_a, cosine_a


def sine_cosine(x):
    """(sin x, cos x), x rad (per lane for a vector): the C library's sincos method (above); beyond
    about 1e8 rad, the C library's own sin and cos; NaN at inf and NaN."""
    ax = magnitude(x)
    small, middle, large = SMALL_ANGLE - ax, MIDDLE_ANGLE - ax, LARGE_ANGLE - ax  # > 0: in the range
    # the kernels' argument a + da: x as it is in the small range; each range past it (where a lane
    # is, so that one run alone skips what it does not need) replaces it in its lanes
    a, da, n = x, 0.0, 0.0
    past_small = any_positive(where_positive(small, -1.0, 1.0))
    if past_small:  # middle range: pi/2 - |x| as a + da
        y = HP0 - ax
        a_middle = y + HP1
        da_middle = (y - a_middle) + HP1
        a = where_positive(small, a, where_positive(middle, a_middle, 0.0))
        da = where_positive(small, da, where_positive(middle, da_middle, 0.0))
    past_middle = any_positive(where_positive(middle, -1.0, 1.0))
    if past_middle:  # large range: x - xn pi/2 as a + da, and the quadrant n = xn mod 4
        xn = multiply_add(x, HPINV, TOINT) - TOINT
        r = multiply_add(-xn, MP2, multiply_add(-xn, MP1, x))
        t = multiply_add(-xn, PP3, r)
        da_large = multiply_add(-xn, PP3, r - t)
        a_large = multiply_add(-xn, PP4, t)
        da_large = da_large + multiply_add(-xn, PP4, t - a_large)
        fourths = truncated(0.25 * xn)
        n = xn - 4.0 * where_positive(fourths - 0.25 * xn, fourths - 1.0, fourths)
        flip = where_positive(1.0 - magnitude(n - 1.5), -1.0, 1.0)  # n = 1, 2: the kernels at -(a + da)
        a = where_positive(middle, a, where_positive(large, flip * a_large, 0.0))  # in no range: 0, not used
        da = where_positive(middle, da, where_positive(large, flip * da_large, 0.0))
    sine_a, cosine_a = _kernels(a, da)
    sin_x, cos_x = sine_a, cosine_a  # the small range
    if past_small:
        sin_x = where_positive(middle, where_positive(x, magnitude(cosine_a), -magnitude(cosine_a)), x - x)
        cos_x = where_positive(middle, sine_a, x - x)
        if past_middle:
            cosine_n = where_positive(n - 1.5, -cosine_a, cosine_a)
            odd = 0.5 - magnitude(magnitude(n - 2.0) - 1.0)  # > 0 for n = 1, 3
            sin_x = where_positive(middle, sin_x, where_positive(large, where_positive(odd, cosine_n, sine_a), sin_x))
            cos_x = where_positive(middle, cos_x, where_positive(large, where_positive(odd, sine_a, cosine_n), cos_x))
        sin_x = where_positive(small, sine_a, sin_x)
        cos_x = where_positive(small, cosine_a, cos_x)
    sin_x = where_positive(TINY_ANGLE - ax, x, sin_x)
    cos_x = where_positive(TINY_ANGLE - ax, 1.0, cos_x)
    beyond = where_positive(large, -1.0, where_positive(ax - LARGEST, -1.0, 1.0))  # finite, past the reduction
    if any_positive(beyond):
        sin_x = where_positive(beyond, sine(x), sin_x)
        cos_x = where_positive(beyond, cosine(x), cos_x)
    return sin_x, cos_x


def _takes(x) -> bool:
    return x == float64xW or isinstance(x, (types.Float, types.Integer))


# Compiled, each is its own source again (one implementation), typed for floats and vectors.
overload(expm1)(lambda u: expm1 if _takes(u) else None)
overload(hyperbolic_tangent)(lambda x: hyperbolic_tangent if _takes(x) else None)
overload(_kernels, inline="always")(lambda a, da: _kernels if _takes(a) and _takes(da) else None)
overload(sine_cosine)(lambda x: sine_cosine if _takes(x) else None)

__all__ = ["expm1", "hyperbolic_tangent", "sine_cosine"]
