"""A float64 vector of :data:`WIDTH` lanes for Numba kernels, so that one kernel's source serves
one run and several runs side by side.

A kernel written with the accessors below (:func:`get`, :func:`get2`, :func:`put`) and the math
helpers (:func:`cosine`, :func:`sine`, :func:`inverse_root`, :func:`magnitude`, :func:`truncated`,
:func:`multiply_add`, :func:`times_power_of_two`, :func:`lookup`, the selections :func:`where_positive`,
:func:`plus_nonzero` and the test :func:`any_positive`) compiles, for plain arrays, to the
scalar code it would be with ``a[i]``; given *lane arrays*, with one more trailing axis of
:data:`WIDTH` (a (rows, W) array for a vector, (rows, cols, W) for a table), every value it
computes is a :data:`float64xW`, one run per lane, and every ``+ - * /`` a vector instruction on
W doubles. IEEE arithmetic is exact per lane, so lane i of the vector code gives the same bits
as the scalar code on lane i's data (no fused multiply-add: Numba does not contract without
fastmath; :func:`multiply_add` is the one fused operation, asked for by name). :func:`cosine` and
:func:`sine` are the C library's, lane by lane; the sine and cosine and the hyperbolic tangent the
kernels take are written in these helpers (:mod:`exosmc.elementary`), so they are vector code too.

The width is the CPU's: 8 where it has AVX-512 (one register of eight doubles; 10 % less time
in the rigid body than two of four on a Zen 5), 4 elsewhere (AVX). Which lanes share a vector
changes no lane's bits.

A Python float or int meets a vector as W copies of itself (``0.0`` starts a sum of vectors);
comparisons and branches on vectors are not defined: a kernel branches on scalars only (loop
bounds, flags) and selects per lane with :func:`where_positive` or :func:`plus_nonzero`.
"""

from __future__ import annotations

import math
import operator
from fractions import Fraction

import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.core.extending import intrinsic, lower_builtin, lower_cast, models, overload, register_model
from numba.core.typeconv import Conversion
from numba.core.typing.templates import AbstractTemplate, infer_global, signature

from exosmc.blas import cpu_flags

#: Lanes of a vector: eight doubles (an AVX-512 register) on a CPU that has them, else four (AVX).
WIDTH = 8 if "avx512f" in cpu_flags() else 4
_VECTOR = ir.VectorType(ir.DoubleType(), WIDTH)
_I32 = ir.IntType(32)


class Float64xW(types.Type):
    """Numba type of :data:`WIDTH` float64 lanes (an LLVM ``<W x double>``)."""

    def __init__(self):
        super().__init__(name=f"float64x{WIDTH}")

    def unify(self, typingctx, other):
        # a variable that starts as 0.0 and then holds vectors is a vector
        return self if isinstance(other, (types.Float, types.Integer)) else None

    def can_convert_from(self, typingctx, other):
        return Conversion.safe if isinstance(other, (types.Float, types.Integer)) else None


float64xW = Float64xW()


@register_model(Float64xW)
class _VectorModel(models.PrimitiveModel):
    def __init__(self, dmm, fe_type):
        super().__init__(dmm, fe_type, _VECTOR)


def _splat(builder, value, vector_type=_VECTOR):
    vector = ir.Constant(vector_type, ir.Undefined)
    for i in range(WIDTH):
        vector = builder.insert_element(vector, value, ir.Constant(_I32, i))
    return vector


@lower_cast(types.Float, float64xW)
@lower_cast(types.Integer, float64xW)
def _number_to_vector(context, builder, fromty, toty, value):
    return _splat(builder, context.cast(builder, value, fromty, types.float64))


def _is_operand(t) -> bool:
    return t == float64xW or isinstance(t, (types.Float, types.Integer))


def _arithmetic(op, method: str) -> None:
    @infer_global(op)
    class _Typing(AbstractTemplate):
        def generic(self, args, kws):
            if len(args) == 2 and float64xW in args and all(_is_operand(a) for a in args):
                return signature(float64xW, float64xW, float64xW)

    @lower_builtin(op, float64xW, float64xW)
    def _lower(context, builder, sig, args):
        return getattr(builder, method)(*args)


for _op, _method in ((operator.add, "fadd"), (operator.sub, "fsub"), (operator.mul, "fmul"),
                     (operator.truediv, "fdiv"), (operator.iadd, "fadd"), (operator.isub, "fsub"),
                     (operator.imul, "fmul"), (operator.itruediv, "fdiv")):
    _arithmetic(_op, _method)


@infer_global(operator.neg)
class _Negation(AbstractTemplate):
    def generic(self, args, kws):
        if len(args) == 1 and args[0] == float64xW:
            return signature(float64xW, float64xW)


@lower_builtin(operator.neg, float64xW)
def _lower_negation(context, builder, sig, args):
    return builder.fneg(args[0])


def _row_pointer(context, builder, array_type, array, row):
    """Pointer to the WIDTH doubles of ``row`` of a C-contiguous lane array (rows flattened)."""
    data = context.make_array(array_type)(context, builder, value=array).data
    offset = builder.mul(row, ir.Constant(row.type, WIDTH))
    return builder.bitcast(builder.gep(data, [offset]), _VECTOR.as_pointer())


@intrinsic
def _load(typingctx, array, row):
    def codegen(context, builder, sig, args):
        return builder.load(_row_pointer(context, builder, sig.args[0], args[0], args[1]), align=8)

    return signature(float64xW, array, row), codegen


@intrinsic
def _store(typingctx, array, row, value):
    def codegen(context, builder, sig, args):
        vector = context.cast(builder, args[2], sig.args[2], float64xW)
        builder.store(vector, _row_pointer(context, builder, sig.args[0], args[0], args[1]), align=8)
        return context.get_dummy_value()

    return signature(types.void, array, row, value), codegen


@intrinsic
def lane(typingctx, vector, i):
    """Lane ``i`` of a vector, a float."""
    def codegen(context, builder, sig, args):
        return builder.extract_element(args[0], builder.trunc(args[1], _I32))

    return signature(types.float64, vector, i), codegen


@intrinsic
def _with_lane(typingctx, vector, i, value):
    """The vector with lane ``i`` replaced by the float ``value``."""
    def codegen(context, builder, sig, args):
        scalar = context.cast(builder, args[2], sig.args[2], types.float64)
        return builder.insert_element(args[0], scalar, builder.trunc(args[1], _I32))

    return signature(float64xW, vector, i, value), codegen


def _lanes(array, scalar_ndim: int) -> bool:
    """Whether a typed array argument is a lane array (one more axis than its scalar form)."""
    if not isinstance(array, types.Array):
        return False
    if array.ndim == scalar_ndim + 1 and array.layout == "C":
        return True
    if array.ndim == scalar_ndim:
        return False
    raise TypeError(f"exosmc.simd: a {array.ndim}-D array where a {scalar_ndim}-D one or its C-contiguous lane "
                    "form was expected")


def get(a, i):
    """``a[i]``: a float, or a vector of lane array ``a`` (rows, W)."""
    return a[i]


def get2(a, i, j):
    """``a[i, j]``: a float, or a vector of lane table ``a`` (rows, cols, W)."""
    return a[i, j]


def put(a, i, value):
    """``a[i] = value``, or lane row i of ``a`` (rows, W) = the vector (or float) ``value``."""
    a[i] = value


def cosine(x):
    """cos(x) by the C library, lane by lane for a vector (a NumPy array element by element).
    :func:`exosmc.elementary.sine_cosine` is the same in vector instructions."""
    return _c_cos(x).astype(float) if np.ndim(x) else math.cos(x)


def sine(x):
    """sin(x) by the C library, lane by lane for a vector (a NumPy array element by element)."""
    return _c_sin(x).astype(float) if np.ndim(x) else math.sin(x)


def _elementwise(function):
    """``function`` element by element, NaN where it is not defined (at inf: NaN, as compiled)."""
    return np.frompyfunc(lambda v: function(v) if math.isfinite(v) else math.nan, 1, 1)


_c_cos, _c_sin = _elementwise(math.cos), _elementwise(math.sin)


def inverse_root(s):
    """1 / sqrt(s) where s > 0, NaN elsewhere (lane by lane for a vector)."""
    return 1.0 / math.sqrt(s) if s > 0.0 else math.nan


def magnitude(x):
    """|x| (per lane for a vector; a NumPy array element by element)."""
    return abs(x)


def truncated(x):
    """x rounded toward zero, a float (per lane): NaN and the infinities stay what they are."""
    return np.trunc(x) if np.ndim(x) else float(np.trunc(x))


def multiply_add(a, b, c):
    """a b + c rounded once (IEEE 754's fusedMultiplyAdd; per lane for vectors): the FMA
    instruction where the CPU has one, an exact emulation otherwise, the same bits either way.
    Interpreted, through exact rationals (``math.fma`` where Python has it)."""
    if np.ndim(a) or np.ndim(b) or np.ndim(c):
        with np.errstate(invalid="ignore"):  # inf * 0 is NaN, as it is compiled
            return _fma_elementwise(a, b, c).astype(float)
    return _fma(float(a), float(b), float(c))


def _fma_exact(a: float, b: float, c: float) -> float:
    if not (math.isfinite(a) and math.isfinite(b)):
        return a * b + c  # the product is an infinity or a NaN, exactly
    if not math.isfinite(c):
        return c
    exact = Fraction(a) * Fraction(b) + Fraction(c)
    if exact == 0:  # the sign IEEE gives a*b + c (a*b is then exact: it is -c)
        return a * b + c
    try:
        return float(exact)
    except OverflowError:
        return math.copysign(math.inf, exact)


_fma = getattr(math, "fma", _fma_exact)
_fma_elementwise = np.frompyfunc(_fma, 3, 1)


def lookup(table, index):
    """``table[index]`` for a 1-D float64 array and a float of an integer value in its range (per
    lane for a vector: a gather). Unchecked when compiled: the caller keeps every lane in range."""
    if np.ndim(index):
        return table[np.asarray(index).astype(np.int64)]
    return float(table[int(index)])


def any_positive(s) -> bool:
    """Whether s > 0 (in any lane, for a vector): a scalar a kernel can branch on."""
    return bool(np.any(np.asarray(s) > 0.0))


def times_power_of_two(y, k):
    """y 2^k for a float k of an integer value, by adding k to y's exponent: exact, and the C
    library's ``ldexp``, where y and y 2^k are normal numbers (per lane; any other lane gets some
    number, not a trap). Interpreted, by ``ldexp``."""
    if np.ndim(y) or np.ndim(k):
        k = np.clip(np.where(np.isnan(k), 0.0, k), -2048.0, 2048.0).astype(np.int64)
        with np.errstate(over="ignore", under="ignore"):
            return np.ldexp(y, k)
    k = 0 if math.isnan(k) else int(max(-2048.0, min(2048.0, k)))  # as the compiled form clamps it
    try:
        return math.ldexp(y, k)
    except OverflowError:
        return math.copysign(math.inf, y)


def where_positive(s, value, otherwise):
    """``value`` where s > 0, else ``otherwise`` (per lane for vectors; NaN is not > 0): a branch
    a kernel can take on vectors. Interpreted, a lane array's row (a NumPy array) is taken
    element by element."""
    if np.ndim(s):
        return np.where(s > 0.0, value, otherwise)
    return value if s > 0.0 else otherwise


def plus_nonzero(u, t):
    """u + t where t != 0, else u (per lane): adding 0.0 would change nothing but a -0.0 of u.
    Interpreted, a lane array's row is taken element by element."""
    if np.ndim(t):
        return np.where(t != 0.0, u + t, u)
    return u + t if t != 0.0 else u


@overload(get, inline="always")
def _get(a, i):
    if _lanes(a, 1):
        return lambda a, i: _load(a, i)
    return lambda a, i: a[i]


@overload(get2, inline="always")
def _get2(a, i, j):
    if _lanes(a, 2):
        return lambda a, i, j: _load(a, i * a.shape[1] + j)
    return lambda a, i, j: a[i, j]


@overload(put, inline="always")
def _put(a, i, value):
    if _lanes(a, 1):
        return lambda a, i, value: _store(a, i, value)

    def scalar(a, i, value):
        a[i] = value

    return scalar


def _lane_by_lane(function):
    """An overload of ``function``'s helper: the scalar function, or it on each of a vector's lanes."""
    def overloaded(x):
        if x == float64xW:
            def by_lane(x):
                out = x
                for i in range(WIDTH):
                    out = _with_lane(out, i, function(lane(x, i)))
                return out

            return by_lane
        return lambda x: function(x)

    return overloaded


overload(cosine)(_lane_by_lane(math.cos))
overload(sine)(_lane_by_lane(math.sin))


@intrinsic
def _select(typingctx, s, value, otherwise, nonzero):
    """Per lane: ``value`` where s > 0 (``nonzero`` False) or s != 0 (True, NaN included), else
    ``otherwise``; value and otherwise vectors or floats."""
    if not isinstance(nonzero, types.BooleanLiteral):
        return None

    def codegen(context, builder, sig, args):
        first = context.cast(builder, args[1], sig.args[1], float64xW)
        other = context.cast(builder, args[2], sig.args[2], float64xW)
        zero = _constant(_VECTOR, 0.0)
        if nonzero.literal_value:
            mask = builder.fcmp_unordered("!=", args[0], zero)
        else:
            mask = builder.fcmp_ordered(">", args[0], zero)
        return builder.select(mask, first, other)

    return signature(float64xW, s, value, otherwise, nonzero), codegen


def _vector_or_number(*args) -> bool:
    return float64xW in args and all(_is_operand(a) for a in args)


@overload(where_positive)
def _where_positive(s, value, otherwise):
    if s == float64xW and _vector_or_number(s, value, otherwise):
        return lambda s, value, otherwise: _select(s, value, otherwise, False)
    if isinstance(s, (types.Float, types.Integer)):
        return lambda s, value, otherwise: value if s > 0.0 else otherwise


@overload(plus_nonzero)
def _plus_nonzero(u, t):
    if t == float64xW and _vector_or_number(u, t):
        return lambda u, t: _select(t, u + t, u, True)
    if isinstance(t, (types.Float, types.Integer)) and isinstance(u, (types.Float, types.Integer)):
        return lambda u, t: u + t if t != 0.0 else u


@overload(inverse_root)
def _inverse_root(s):
    if s == float64xW:
        return lambda s: _select(s, 1.0 / _sqrt(s), math.nan, False)
    return lambda s: 1.0 / math.sqrt(s) if s > 0.0 else math.nan


_I64 = ir.IntType(64)


def _ir_type(t):
    """The LLVM type of a float64 or a vector, and its integer twin (None for another type)."""
    if t == float64xW:
        return _VECTOR, ir.VectorType(_I64, WIDTH)
    if isinstance(t, types.Float) and t.bitwidth == 64:
        return ir.DoubleType(), _I64
    return None


def _constant(llvm_type, value):
    if isinstance(llvm_type, ir.VectorType):
        return ir.Constant(llvm_type, [value] * WIDTH)
    return ir.Constant(llvm_type, value)


def _llvm_call(name: str, sig, builder, args):
    """A call of LLVM's ``llvm.<name>`` on the float64s or vectors of ``args``."""
    llvm_type, _ = _ir_type(sig.args[0])
    suffix = f"v{WIDTH}f64" if isinstance(llvm_type, ir.VectorType) else "f64"
    function = cgutils.get_or_insert_function(builder.module, ir.FunctionType(llvm_type, [llvm_type] * len(args)),
                                              f"llvm.{name}.{suffix}")
    return builder.call(function, list(args))


def _unary(name: str):
    """An intrinsic applying ``llvm.<name>`` to a float64 or a vector."""
    @intrinsic
    def apply(typingctx, x):
        if _ir_type(x) is None:
            return None
        return signature(x, x), lambda context, builder, sig, args: _llvm_call(name, sig, builder, args)

    return apply


@intrinsic
def _fused(typingctx, a, b, c):
    """``llvm.fma`` on three float64s or three vectors: one rounding (the FMA instruction, or
    LLVM's exact emulation on a CPU without one)."""
    if _ir_type(a) is None or not a == b == c:
        return None
    return signature(a, a, b, c), lambda context, builder, sig, args: _llvm_call("fma", sig, builder, args)


_sqrt, _fabs, _trunc = (_unary(name) for name in ("sqrt", "fabs", "trunc"))


@intrinsic
def _scale(typingctx, y, k):
    """y with k (a float, clamped to +-2048, NaN as 0) added to its exponent field."""
    if _ir_type(y) is None or k != y:
        return None

    def codegen(context, builder, sig, args):
        llvm_type, int_type = _ir_type(sig.args[0])
        y_value, k_value = args
        limit = _constant(llvm_type, 2048.0)
        k_value = builder.select(builder.fcmp_ordered("ord", k_value, k_value), k_value, _constant(llvm_type, 0.0))
        k_value = builder.select(builder.fcmp_ordered(">", k_value, limit), limit, k_value)
        k_value = builder.select(builder.fcmp_ordered("<", k_value, builder.fneg(limit)), builder.fneg(limit), k_value)
        shift = builder.shl(builder.fptosi(k_value, int_type), _constant(int_type, 52))
        bits = builder.add(builder.bitcast(y_value, int_type), shift)
        return builder.bitcast(bits, llvm_type)

    return signature(y, y, k), codegen


def _as_float(t) -> bool:
    return isinstance(t, (types.Float, types.Integer))


def _compiled_as(function, apply) -> None:
    """The compiled form of the one-argument ``function``: the intrinsic ``apply`` on a vector or a float."""
    @overload(function)
    def _typed(x):
        if x == float64xW:
            return lambda x: apply(x)
        if _as_float(x):
            return lambda x: apply(float(x))


_compiled_as(magnitude, _fabs)
_compiled_as(truncated, _trunc)


@overload(multiply_add)
def _multiply_add(a, b, c):
    if float64xW in (a, b, c) and _vector_or_number(a, b, c):
        return lambda a, b, c: _fused(_vector(a), _vector(b), _vector(c))
    if _as_float(a) and _as_float(b) and _as_float(c):
        return lambda a, b, c: _fused(float(a), float(b), float(c))


@intrinsic
def _gather(typingctx, table, index):
    """The vector of ``table[index[i]]`` (``llvm.masked.gather``, every lane on; a float64 1-D table)."""
    def codegen(context, builder, sig, args):
        i64 = ir.VectorType(_I64, WIDTH)
        data = builder.ptrtoint(context.make_array(sig.args[0])(context, builder, value=args[0]).data, _I64)
        addresses = builder.add(_splat(builder, data, i64),
                                builder.mul(builder.fptosi(args[1], i64), ir.Constant(i64, [8] * WIDTH)))
        pointers = builder.inttoptr(addresses, ir.VectorType(ir.DoubleType().as_pointer(), WIDTH))
        every = ir.Constant(ir.VectorType(ir.IntType(1), WIDTH), [1] * WIDTH)
        function = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(_VECTOR, [pointers.type, _I32, every.type, _VECTOR]),
            f"llvm.masked.gather.v{WIDTH}f64.v{WIDTH}p0f64")
        return builder.call(function, [pointers, ir.Constant(_I32, 8), every, ir.Constant(_VECTOR, ir.Undefined)])

    return signature(float64xW, table, index), codegen


@overload(lookup)
def _lookup(table, index):
    if not (isinstance(table, types.Array) and table.ndim == 1 and table.dtype == types.float64):
        return None
    if index == float64xW:
        return lambda table, index: _gather(table, index)
    if _as_float(index):
        return lambda table, index: table[int(index)]


@intrinsic
def _any_positive(typingctx, s):
    """Whether any lane of s is > 0 (an ordered comparison: NaN is not)."""
    def codegen(context, builder, sig, args):
        mask = builder.fcmp_ordered(">", args[0], _constant(_VECTOR, 0.0))
        bits = builder.bitcast(mask, ir.IntType(WIDTH))
        return builder.icmp_unsigned("!=", bits, ir.Constant(ir.IntType(WIDTH), 0))

    return signature(types.boolean, s), codegen


@overload(any_positive)
def _any_positive_overload(s):
    if s == float64xW:
        return lambda s: _any_positive(s)
    if _as_float(s):
        return lambda s: s > 0.0


@overload(times_power_of_two)
def _times_power_of_two(y, k):
    if float64xW in (y, k) and _vector_or_number(y, k):
        return lambda y, k: _scale(_vector(y), _vector(k))
    if _as_float(y) and _as_float(k):
        return lambda y, k: _scale(float(y), float(k))


@intrinsic
def _vector(typingctx, x):
    """x as a vector (a float: W copies)."""
    if not _is_operand(x):
        return None

    def codegen(context, builder, sig, args):
        return context.cast(builder, args[0], sig.args[0], float64xW)

    return signature(float64xW, x), codegen


__all__ = ["WIDTH", "any_positive", "cosine", "float64xW", "get", "get2", "inverse_root", "lane", "lookup", "magnitude", "multiply_add", "plus_nonzero", "put",
           "sine", "times_power_of_two", "truncated", "where_positive"]
