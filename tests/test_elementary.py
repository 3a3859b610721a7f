"""exosmc.elementary's tanh, expm1 and sine_cosine, and the simd helpers they are written in: the
same bits compiled on floats, compiled on vectors (whatever the lane) and interpreted; within an
ulp or two of the function to 50 digits (decimal, an oracle of its own); and, where the C library's
functions are the code whose arithmetic they follow, its bits."""

from __future__ import annotations

import math
import platform
from decimal import Decimal, localcontext
from fractions import Fraction

import numba
import numpy as np
import pytest

from exosmc.blas import cpu_flags
from exosmc.elementary import (INV_LN2, LARGE_ANGLE, LN2_HI, LN2_LO, SINCOS_TABLE, TABLE_POINTS, expm1,
                                hyperbolic_tangent, sine_cosine)
from exosmc.simd import WIDTH, get, magnitude, multiply_add, put, times_power_of_two, truncated

EDGES = [0.0, -0.0, 2.0**-55, -(2.0**-55), math.nextafter(2.0**-55, 0.0), 5e-324, -5e-324, 1e-300, 1.0, -1.0,
         math.nextafter(1.0, 0.0), 22.0, -22.0, math.nextafter(22.0, 0.0), math.inf, -math.inf, math.nan,
         0.1732867951399863, 0.5198603854199589, 0.75, 19.0, 28.0]


def _inputs(count: int, seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    scales = rng.choice([1e-17, 1e-8, 1e-3, 0.1, 0.5, 1.0, 3.0, 10.0, 30.0], count)
    return np.concatenate([EDGES, rng.standard_normal(count) * scales])


def _same(a, b) -> bool:
    return np.asarray(a, dtype=float).tobytes() == np.asarray(b, dtype=float).tobytes()


@numba.njit
def _tanh_each(x, out):
    for i in range(x.shape[0]):
        put(out, i, hyperbolic_tangent(get(x, i)))


def _lanes(x: np.ndarray) -> np.ndarray:
    rows = -(-x.size // WIDTH)
    padded = np.concatenate([x, np.zeros(rows * WIDTH - x.size)])
    return np.ascontiguousarray(padded.reshape(rows, WIDTH))


def test_tanh_is_the_same_bits_on_floats_on_vectors_in_any_lane_and_interpreted():
    x = _inputs(3000)
    alone = np.empty_like(x)
    _tanh_each(x, alone)
    for shift in (0, 1, WIDTH - 1):  # every value in other lanes, beside other values
        rolled = np.roll(x, shift)
        out = np.empty((rolled.size // WIDTH + 1, WIDTH))
        _tanh_each(_lanes(rolled), out)
        assert _same(np.roll(out.ravel()[:x.size], -shift), alone)
    few = x[:400]
    assert _same([hyperbolic_tangent(float(v)) for v in few], alone[:400])  # interpreted, floats
    assert _same(hyperbolic_tangent(few), alone[:400])  # interpreted, a NumPy array as the lanes


def test_tanh_keeps_its_special_values_and_is_odd():
    x = _inputs(2000, seed=5)
    out = np.empty_like(x)
    _tanh_each(x, out)
    negated = np.empty_like(x)
    _tanh_each(-x, negated)
    numbers = ~np.isnan(x)
    assert _same(negated[numbers], -out[numbers])  # odd, bit for bit
    special = np.empty(5)
    _tanh_each(np.array([0.0, -0.0, math.inf, -math.inf, math.nan]), special)
    assert _same(special[:4], [0.0, -0.0, 1.0, -1.0]) and math.isnan(special[4])
    finite = np.isfinite(x)
    assert np.all(np.abs(out[finite]) <= 1.0)


def _tanh_50_digits(x: float) -> Decimal:
    with localcontext() as context:
        context.prec = 60
        d = Decimal(x)
        if abs(x) < 1e-6:  # the series: e^2x - 1 would cancel
            return d - d**3 / 3 + 2 * d**5 / 15 - 17 * d**7 / 315
        e = (2 * d).exp()
        return (e - 1) / (e + 1)


def _expm1_50_digits(u: float) -> Decimal:
    with localcontext() as context:
        context.prec = 60
        d = Decimal(u)
        if abs(u) < 1e-6:
            return d + d**2 / 2 + d**3 / 6 + d**4 / 24
        return d.exp() - 1


def _ulps(got: float, exact: Decimal) -> float:
    return float(abs(Decimal(got) - exact) / Decimal(math.ulp(float(exact))))


def test_tanh_is_within_two_ulps_of_the_function_to_50_digits():
    """fdlibm states an error under 2.5 ulp for tanh's method; seen here: at most 1.2."""
    x = _inputs(4000, seed=11)
    x = x[np.isfinite(x) & (x != 0.0)]
    out = np.empty_like(x)
    _tanh_each(x, out)
    worst = max(_ulps(float(o), _tanh_50_digits(float(v))) for v, o in zip(x, out))
    assert worst < 2.0


def test_expm1_is_within_one_ulp_of_the_function_to_50_digits():
    rng = np.random.default_rng(13)
    u = np.concatenate([rng.uniform(-60.0, 60.0, 2000), rng.standard_normal(1000) * 1e-3,
                        rng.uniform(-700.0, 700.0, 500), [1e-300, -1e-17, 0.34, -0.35, 1.04, -1.04]])

    @numba.njit
    def each(u, out):
        for i in range(u.shape[0]):
            put(out, i, expm1(get(u, i)))

    alone, lanes = np.empty_like(u), np.empty((u.size // WIDTH + 1, WIDTH))
    each(u, alone)
    each(_lanes(u), lanes)
    assert _same(lanes.ravel()[:u.size], alone)
    assert _same(expm1(u[:300]), alone[:300])  # interpreted
    assert max(_ulps(float(o), _expm1_50_digits(float(v))) for v, o in zip(u, alone)) < 1.0


def _glibc_fma_build() -> bool:
    """The C library is glibc on an x86-64 CPU with FMA and AVX2, whose dispatch then takes its FMA
    builds of expm1 and sincos: the code exosmc.elementary follows (read off 2.36; 2.28, which
    rewrote sin and cos, to 2.40, after which some functions were rewritten again)."""
    name, version = platform.libc_ver()
    if name != "glibc" or platform.machine() != "x86_64" or not {"fma", "avx2"} <= cpu_flags():
        return False
    return (2, 28) <= tuple(int(p) for p in version.split(".")[:2]) < (2, 41)


@pytest.mark.skipif(not _glibc_fma_build(), reason="the C library's tanh is not the code followed here")
def test_tanh_and_expm1_are_the_c_librarys_bits_where_it_is_that_code():
    x = _inputs(20000, seed=17)
    out = np.empty_like(x)
    _tanh_each(x, out)
    assert _same(out[~np.isnan(x)], [math.tanh(v) for v in x[~np.isnan(x)]])
    u = np.random.default_rng(19).uniform(-45.0, 45.0, 20000)
    assert _same(expm1(u), [math.expm1(v) for v in u])


def test_the_reduction_constants_are_ln2_in_two_parts():
    with localcontext() as context:
        context.prec = 60
        ln2 = Decimal(2).ln()
        assert abs(Decimal(LN2_HI) + Decimal(LN2_LO) - ln2) < Decimal(2) ** -85
        assert INV_LN2 == float(1 / ln2)
    assert Fraction(LN2_HI).numerator.bit_length() <= 32  # so k LN2_HI is exact for |k| < 2^20


def test_multiply_add_rounds_once_on_floats_vectors_and_interpreted():
    tiny = 2.0**-52
    cases = [(1.0 + tiny, 1.0 - tiny, -1.0), (0.1, 10.0, -1.0), (3.0, 1.0 / 3.0, -1.0), (-0.0, 1.0, -0.0),
             (0.0, -1.0, 0.0), (1e308, 10.0, -math.inf), (math.inf, 0.0, 1.0), (math.nan, 1.0, 2.0), (2.0, 3.0, 4.0)]
    rng = np.random.default_rng(23)
    cases += [tuple(v) for v in rng.standard_normal((200, 3)) * rng.choice([1e-8, 1.0, 1e8], (200, 3))]
    a, b, c = (np.array(column) for column in zip(*cases))
    exact = []
    for x, y, z in cases:
        if all(map(math.isfinite, (x, y, z))):
            value = Fraction(x) * Fraction(y) + Fraction(z)
            exact.append(x * y + z if value == 0 else float(value))
        else:  # written out: an infinite product, or a finite one and an infinite addend
            exact.append(x * y + z if not (math.isfinite(x) and math.isfinite(y)) else z)

    @numba.njit
    def each(a, b, c, out):
        for i in range(a.shape[0]):
            put(out, i, multiply_add(get(a, i), get(b, i), get(c, i)))

    alone, lanes = np.empty_like(a), np.empty((a.size // WIDTH + 1, WIDTH))
    each(a, b, c, alone)
    each(_lanes(a), _lanes(b), _lanes(c), lanes)
    assert _same(alone, exact) and _same(lanes.ravel()[:a.size], exact)
    assert _same([multiply_add(*case) for case in cases], exact) and _same(multiply_add(a, b, c), exact)
    assert alone[0] == -(2.0**-104) and (1.0 + tiny) * (1.0 - tiny) - 1.0 == 0.0  # one rounding, not two


def test_magnitude_truncation_and_scaling_are_exact_per_lane():
    x = np.array([-0.0, 0.0, -2.5, 2.5, -1e300, 7.999999999999999, math.inf, -math.inf, math.nan, -3.5, 1e-310, 0.5])
    k = np.array([0.0, 3.0, -3.0, 52.0, -1.0, 1.0, 0.0, 0.0, 0.0, 10.0, 0.0, -1000.0])

    @numba.njit
    def each(x, k, mag, trunc, scaled):
        for i in range(x.shape[0]):
            put(mag, i, magnitude(get(x, i)))
            put(trunc, i, truncated(get(x, i)))
            put(scaled, i, times_power_of_two(get(x, i), get(k, i)))

    outs = [np.empty_like(x) for _ in range(3)]
    lane_outs = [np.empty((x.size // WIDTH + 1, WIDTH)) for _ in range(3)]
    each(x, k, *outs)
    each(_lanes(x), _lanes(k), *lane_outs)
    normal = np.isfinite(x) & (np.abs(x) >= 2.2250738585072014e-308)  # ldexp's meaning where both are normal
    for here, there in zip(outs, lane_outs):
        assert _same(here, there.ravel()[:x.size])
    assert _same(outs[0], np.abs(x)) and _same(outs[1], np.trunc(x))
    assert _same(outs[2][normal], [math.ldexp(v, int(e)) for v, e in zip(x[normal], k[normal])])
    assert _same(magnitude(x), np.abs(x)) and _same(truncated(x), np.trunc(x))
    assert _same(times_power_of_two(x[normal], k[normal]), outs[2][normal])


# -- sine and cosine ---------------------------------------------------------------------------------

ANGLES = [0.0, -0.0, 2.0**-27, -(2.0**-27), math.nextafter(2.0**-27, 0.0), 1e-300, 5e-324, 0.126, 0.12599999999999999,
          0.85546875, -0.85546875, math.nextafter(0.85546875, 0.0), 2.426265, 2.4262650000000004, math.pi / 2,
          -math.pi / 2, math.pi, 3 * math.pi / 2, 1e6, -40.0, 105414349.0, math.nextafter(LARGE_ANGLE, 0.0),
          LARGE_ANGLE, 1e9, -1e15, 1e300, math.inf, -math.inf, math.nan, 6381956970095103.0 * 2.0**797]


def _angles(count: int, seed: int = 29) -> np.ndarray:
    rng = np.random.default_rng(seed)
    scales = rng.choice([1e-9, 0.1, 0.5, 1.0, 2.0, 4.0, 100.0, 1e6], count)
    return np.concatenate([ANGLES, rng.standard_normal(count) * scales])


@numba.njit
def _sine_cosine_each(x, s, c):
    for i in range(x.shape[0]):
        sin_x, cos_x = sine_cosine(get(x, i))
        put(s, i, sin_x)
        put(c, i, cos_x)


def _pairs(x: np.ndarray, lanes: bool = False):
    if not lanes:
        s, c = np.empty_like(x), np.empty_like(x)
        _sine_cosine_each(x, s, c)
        return s, c
    xl = _lanes(x)
    s, c = np.empty_like(xl), np.empty_like(xl)
    _sine_cosine_each(xl, s, c)
    return s.ravel()[:x.size], c.ravel()[:x.size]


def test_sine_cosine_is_the_same_bits_on_floats_on_vectors_in_any_lane_and_interpreted():
    """Every range (the tiny, the table's, pi/2 - |x|, the reduction, the C library's beyond it),
    each value beside values of other ranges in a vector, at every lane."""
    x = _angles(3000)
    alone = _pairs(x)
    for shift in (0, 1, WIDTH - 1):
        s, c = _pairs(np.roll(x, shift), lanes=True)
        assert _same(np.roll(s, -shift), alone[0]) and _same(np.roll(c, -shift), alone[1])
    few = x[:300]
    assert _same([sine_cosine(float(v))[0] for v in few], alone[0][:300])
    assert _same([sine_cosine(float(v))[1] for v in few], alone[1][:300])
    with np.errstate(invalid="ignore"):  # inf - inf in the lanes that end as NaN
        s, c = sine_cosine(few)
    assert _same(s, alone[0][:300]) and _same(c, alone[1][:300])
    nan = ~np.isfinite(x)
    assert np.isnan(alone[0][nan]).all() and np.isnan(alone[1][nan]).all()


def _pi(digits: int) -> Decimal:
    """pi by Machin's formula, 16 atan(1/5) - 4 atan(1/239), to ``digits`` digits."""
    with localcontext() as context:
        context.prec = digits + 5

        def atan_inverse(m: int) -> Decimal:
            term = total = Decimal(1) / m
            k, m2 = 1, m * m
            while term > Decimal(10) ** -(digits + 3):
                term /= m2
                total += (-1) ** k * term / (2 * k + 1)
                k += 1
            return total

        return 16 * atan_inverse(5) - 4 * atan_inverse(239)


def _sin_cos_50_digits(x: float, pi: Decimal) -> tuple[Decimal, Decimal]:
    with localcontext() as context:
        context.prec = 90
        d = Decimal(x) % (2 * pi)  # the exact angle, reduced with pi to 110 digits
        sums = []
        for term, k in ((d, 1), (Decimal(1), 0)):
            total = term
            while abs(term) > Decimal(10) ** -80:
                term = -term * d * d / ((k + 1) * (k + 2))
                total, k = total + term, k + 2
            sums.append(total)
        return sums[0], sums[1]


def test_sine_cosine_is_within_one_ulp_of_the_functions_to_50_digits():
    """The method states about 0.55 ulp; seen here at most 0.52 (angles up to 1e6 rad)."""
    pi = _pi(110)
    x = _angles(1500, seed=31)
    x = x[np.isfinite(x) & (np.abs(x) < 1e7)]
    s, c = _pairs(x)
    worst = 0.0
    for v, sv, cv in zip(x, s, c):
        exact_s, exact_c = _sin_cos_50_digits(float(v), pi)
        worst = max(worst, _ulps(float(sv), exact_s), _ulps(float(cv), exact_c))
    assert worst < 1.0


def test_the_sincos_table_holds_sin_and_cos_of_each_point_to_twice_a_double():
    """Identities of the stored parts, in exact decimal arithmetic: sin^2 + cos^2 = 1 and
    sin 2p = 2 sin p cos p, each to 1e-31 (a double's own rounding is 1e-16)."""
    assert SINCOS_TABLE.shape == (4 * TABLE_POINTS,) and not SINCOS_TABLE.flags.writeable
    with localcontext() as context:
        context.prec = 60
        parts = [(Decimal(SINCOS_TABLE[4 * i]) + Decimal(SINCOS_TABLE[4 * i + 1]),
                  Decimal(SINCOS_TABLE[4 * i + 2]) + Decimal(SINCOS_TABLE[4 * i + 3])) for i in range(TABLE_POINTS)]
        for i, (s, c) in enumerate(parts):
            assert abs(s * s + c * c - 1) < Decimal("1e-31"), i
            if 2 * i < TABLE_POINTS:
                assert abs(2 * s * c - parts[2 * i][0]) < Decimal("1e-31"), i
            assert abs(Decimal(SINCOS_TABLE[4 * i + 1])) <= Decimal(math.ulp(SINCOS_TABLE[4 * i] or 1.0)) / 2


@pytest.mark.skipif(not _glibc_fma_build(), reason="the C library's sincos is not the code followed here")
def test_sine_cosine_are_the_c_librarys_bits_where_it_is_that_code():
    x = _angles(200000, seed=37)
    x = x[np.isfinite(x)]
    for lanes in (False, True):
        s, c = _pairs(x, lanes)
        assert _same(s, [math.sin(v) for v in x]) and _same(c, [math.cos(v) for v in x])


def test_beyond_the_reduction_it_is_the_c_librarys_sine_and_cosine_in_any_lane():
    x = np.array([LARGE_ANGLE, 1e9, -3e12, 1e300, 0.5, -2.0, 100.0, 7e8, 1.0, 2e8])
    s, c = _pairs(x, lanes=True)
    assert _same(s, [math.sin(v) for v in x]) and _same(c, [math.cos(v) for v in x])
