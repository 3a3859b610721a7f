"""A component's parameters as one read-only float64 array: the tables it needs, packed; and the
arrays of many runs' components as one array with a row per run.

Every slot kernel of the closed loop takes its parameters as one flat array (so that each slot
kind has one signature whatever the component needs); :func:`pack` lays the tables out and
:func:`table` gives table i back as a 2-D view inside a kernel:

    params = [count, rows_0, cols_0, ..., rows_c-1, cols_c-1, table_0 (row-major), table_1, ...]

Runs side by side (lanes) keep each slot's arrays as :func:`lane_rows`: the runs' arrays end to
end and where each starts, so that lane l's kernel gets exactly its own array (:func:`row`),
whatever its length.
"""

from __future__ import annotations

import numpy as np
from numba import types
from numba.core.extending import intrinsic, overload
from numba.core.imputils import impl_ret_borrowed
from numba.np.arrayobj import make_array, populate_array

from exosmc.jit import compile_kernel


def matrix(flat, rows, cols):
    """The first rows * cols floats of the 1-D C-contiguous ``flat`` as a (rows, cols) C-contiguous
    view (``flat[:rows * cols].reshape((rows, cols))``; compiled, without the general reshape's
    call into Numba's helper library, which slot kernels paid at every table of every sample)."""
    return flat[:rows * cols].reshape((rows, cols))


@intrinsic
def _matrix_view(typingctx, flat, rows, cols):
    if not (isinstance(flat, types.Array) and flat.ndim == 1 and flat.layout == "C"):
        return None
    result = flat.copy(ndim=2, layout="C")

    def codegen(context, builder, signature, args):
        source = make_array(signature.args[0])(context, builder, value=args[0])
        view = make_array(result)(context, builder)
        r = context.cast(builder, args[1], signature.args[1], types.intp)
        c = context.cast(builder, args[2], signature.args[2], types.intp)
        populate_array(view, data=source.data, shape=[r, c], strides=[builder.mul(c, source.itemsize), source.itemsize],
                       itemsize=source.itemsize, meminfo=source.meminfo, parent=source.parent)
        return impl_ret_borrowed(context, builder, result, view._getvalue())

    return result(flat, rows, cols), codegen


@overload(matrix, inline="always")
def _matrix(flat, rows, cols):
    if isinstance(flat, types.Array) and flat.ndim == 1 and flat.layout == "C":
        def view(flat, rows, cols):
            if rows < 0 or cols < 0 or rows * cols > flat.shape[0]:
                raise ValueError("matrix: more cells than the array holds")
            return _matrix_view(flat, rows, cols)

        return view
    return lambda flat, rows, cols: flat[:rows * cols].reshape((rows, cols))


def pack(*tables) -> np.ndarray:
    """The tables (each 0-, 1- or 2-D; a vector is one row, a number one cell) as one read-only
    contiguous float64 array."""
    shaped = [np.atleast_2d(np.asarray(t, dtype=float)) for t in tables]
    for t in shaped:
        if t.ndim != 2:
            raise ValueError(f"pack: a table must have at most 2 dimensions, not {t.ndim}")
    header = [float(len(shaped))] + [float(d) for t in shaped for d in t.shape]
    flat = np.concatenate([np.asarray(header)] + [t.reshape(-1) for t in shaped])
    flat = np.ascontiguousarray(flat)
    flat.setflags(write=False)
    return flat


def table(params, i):
    """Table i of ``params`` (made by :func:`pack`) as a (rows, cols) view."""
    count = int(params[0])
    start = 1 + 2 * count
    for j in range(i):
        start += int(params[1 + 2 * j]) * int(params[2 + 2 * j])
    rows, cols = int(params[1 + 2 * i]), int(params[2 + 2 * i])
    return matrix(params[start:], rows, cols)


table = compile_kernel(table, inline="always")


def unpack(params: np.ndarray) -> list[np.ndarray]:
    """Every table of ``params``, in order (for tests and descriptions)."""
    return [np.asarray(table(params, i)) for i in range(int(params[0]))]


def lane_rows(arrays, writable: bool = True) -> tuple:
    """(flat, offsets): the 1-D float64 ``arrays`` end to end and their bounds, (L + 1,) int64;
    ``flat`` read-only unless ``writable``."""
    arrays = [np.ascontiguousarray(a, dtype=float).reshape(-1) for a in arrays]
    offsets = np.zeros(len(arrays) + 1, dtype=np.int64)
    np.cumsum([a.shape[0] for a in arrays], out=offsets[1:])
    flat = np.concatenate(arrays) if arrays else np.zeros(0)
    if not writable:
        flat.setflags(write=False)
    return flat, offsets


def row(rows, l):
    """Lane l's array of ``rows`` made by :func:`lane_rows` (a view)."""
    return rows[0][rows[1][l]:rows[1][l + 1]]


row = compile_kernel(row, inline="always")

__all__ = ["lane_rows", "matrix", "pack", "row", "table", "unpack"]
